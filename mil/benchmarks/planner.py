"""`mil bench` section `planner`: cold-start and warm replan times of the evasive path planner.

A seeded set of planning problems drawn from the paper's four scenario types (Table 3):
stationary obstacle, front car braking, pedestrian crossing, oncoming car across the centre
line, each with speeds, gaps, offsets and friction varied inside the range where an evasion
exists. Cold: `plan()` from scratch (the QP seeded with a jerk-limited profile, no previous
solution). Warm: `replan()` one replan period later from the ego's state on the plan.
Times are the CPU time of the call (`time.thread_time`), so that other processes on a shared
machine do not inflate them; `cold_wall_ms_p50` is the wall-clock median beside it.
`success_rate` is the share of problems with a plan; `replan_success_rate` the share of those
whose replan succeeded too.
"""

from __future__ import annotations

import math
import time

import numpy as np

from controller.planner import EvasionPlannerQP, PlannerConfig
from controller.types import EgoState, MotionClass, ObjectClass, Plan, RoadInfo, Target
from controller.vehicle import VehicleConfig

SEED = 20240611
PER_TYPE = 60
KINDS = ("stationary", "front_car_brake", "pedestrian", "oncoming")


def ego_state(speed: float, vehicle: VehicleConfig, t: float = 0.0) -> EgoState:
    """The ego driving straight along its lane centre with its front bumper at x = 0."""
    return EgoState(t, -vehicle.cg_to_front, 0.0, 0.0, speed, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _car(track: int, gap: float, y: float, vx: float, ax: float, motion: MotionClass) -> Target:
    heading = math.pi if vx < 0.0 else 0.0
    return Target(
        track, gap + 2.25, y, vx, 0.0, ax, 0.0, 4.5, 1.9, heading, ObjectClass.CAR, motion, gap
    )


def problems(
    seed: int = SEED, per_type: int = PER_TYPE
) -> list[tuple[str, EgoState, tuple[Target, ...], RoadInfo]]:
    """(kind, ego, targets, road) for each problem; deterministic for a seed."""
    rng = np.random.default_rng(seed)
    vehicle = VehicleConfig()
    out = []
    for kind in KINDS:
        for _ in range(per_type):
            mu = float(rng.uniform(0.6, 1.0))
            lanes_right = int(rng.integers(0, 2))
            if kind == "stationary":
                v = float(rng.uniform(15.0, 30.0))
                gap = v * float(rng.uniform(1.4, 2.5))
                targets = (
                    _car(1, gap, float(rng.uniform(-0.3, 0.3)), 0.0, 0.0, MotionClass.STATIONARY),
                )
                road = RoadInfo(3.5, 1, lanes_right, mu)
            elif kind == "front_car_brake":
                v = float(rng.uniform(20.0, 30.0))
                v_lead = float(rng.uniform(10.0, v - 3.0))
                decel = float(rng.uniform(4.0, 8.0))
                # the gap the front bumpers close in t_contact (1.4-2.5 s, steerable, not brakeable)
                t_contact = float(rng.uniform(1.4, 2.5))
                t_b = min(t_contact, v_lead / decel)
                gap = v * t_contact - (v_lead * t_b - 0.5 * decel * t_b**2)
                targets = (_car(1, gap, 0.0, v_lead, -decel, MotionClass.EMERGENCY_BRAKING),)
                road = RoadInfo(3.5, 1, lanes_right, mu)
            elif kind == "pedestrian":
                v = float(rng.uniform(15.0, 25.0))
                gap = v * float(rng.uniform(1.4, 2.2))
                walk = float(rng.uniform(1.0, 2.0))
                y_then = float(rng.uniform(-0.8, 0.5))  # where she is when the ego arrives
                y0 = y_then - walk * gap / v
                targets = (
                    Target(
                        1,
                        gap + 0.3,
                        y0,
                        0.0,
                        walk,
                        0.0,
                        0.0,
                        0.4,
                        0.6,
                        math.pi / 2,
                        ObjectClass.PEDESTRIAN,
                        MotionClass.CROSSING,
                        gap,
                    ),
                )
                road = RoadInfo(3.5, 1, lanes_right, mu)
            else:
                v = float(rng.uniform(12.0, 22.0))
                v_obj = float(rng.uniform(12.0, 22.0))
                ttc_inv = float(rng.uniform(0.4, 0.6))
                across = float(rng.uniform(0.5, 1.2))
                y = 1.75 - across + 0.95
                targets = (_car(1, (v + v_obj) / ttc_inv, y, -v_obj, 0.0, MotionClass.ONCOMING),)
                road = RoadInfo(3.5, 1, 0, mu)
            out.append((kind, ego_state(v, vehicle), targets, road))
    return out


def advance(ego: EgoState, plan: Plan, dt: float, vehicle: VehicleConfig) -> EgoState:
    """The ego's state dt later if it followed the plan exactly (kinematic vehicle)."""
    t = ego.t + dt
    heading = float(np.interp(t, plan.t, plan.heading))
    curvature = float(np.interp(t, plan.t, plan.curvature))
    speed = ego.vx * math.cos(ego.yaw) / math.cos(heading)
    rate = speed * curvature
    return EgoState(
        t,
        float(np.interp(t, plan.t, plan.x)),
        float(np.interp(t, plan.t, plan.y)),
        heading,
        speed,
        vehicle.lr * rate,
        rate,
        0.0,
        float(np.interp(t, plan.t, plan.ay)),
        0.0,
        0.0,
    )


def _shift(target: Target, dt: float) -> Target:
    t_move = dt
    if target.vx * target.ax < 0.0:
        t_move = min(dt, -target.vx / target.ax)
    x = target.x + target.vx * t_move + 0.5 * target.ax * t_move**2
    vx = target.vx + target.ax * t_move
    return Target(
        target.track_id,
        x,
        target.y + target.vy * dt,
        vx,
        target.vy,
        target.ax,
        target.ay,
        target.length,
        target.width,
        target.heading,
        target.cls,
        target.motion,
        target.gap,
    )


def run() -> dict:
    config = PlannerConfig()
    vehicle = VehicleConfig()
    planner = EvasionPlannerQP(config, vehicle)
    cases = problems()
    kind, ego, targets, road = cases[0]
    planner.plan(ego, targets, road)  # first call: imports and caches outside the timing
    cold, wall, warm, solved, replanned = [], [], [], 0, 0
    for _kind, ego, targets, road in cases:
        t0, w0 = time.thread_time(), time.perf_counter()
        result = planner.plan(ego, targets, road)
        cold.append(time.thread_time() - t0)
        wall.append(time.perf_counter() - w0)
        if not result.feasible or result.plan is None:
            continue
        solved += 1
        later = advance(ego, result.plan, config.replan_period, vehicle)
        moved = tuple(_shift(tg, config.replan_period) for tg in targets)
        t0 = time.thread_time()
        again = planner.replan(later, moved, road, result.plan)
        warm.append(time.thread_time() - t0)
        replanned += int(again.feasible)
    cold_ms = np.array(cold) * 1e3
    warm_ms = np.array(warm) * 1e3 if warm else np.array([math.nan])
    return {
        "problems": len(cases),
        "success_rate": solved / len(cases),
        "cold_ms_p50": round(float(np.percentile(cold_ms, 50)), 3),
        "cold_ms_p99": round(float(np.percentile(cold_ms, 99)), 3),
        "warm_ms_p50": round(float(np.percentile(warm_ms, 50)), 3),
        "replan_success_rate": replanned / max(solved, 1),
        "cold_wall_ms_p50": round(float(np.percentile(np.array(wall) * 1e3, 50)), 3),
        "warm_ms_p99": round(float(np.percentile(warm_ms, 99)), 3),
    }
