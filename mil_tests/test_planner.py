"""The evasive path planner end to end: Table 3, geometry, feasibility, replanning (issue 4)."""

from __future__ import annotations

import dataclasses
import math

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from controller.planner import EvasionPlannerQP, PlannerConfig
from controller.types import EgoState, MotionClass, ObjectClass, Plan, RoadInfo, Target
from controller.vehicle import VehicleConfig
from mil.benchmarks.planner import advance, ego_state, problems

VEHICLE = VehicleConfig()
G = 9.81


def _car(track, gap, y, vx, ax, motion):
    heading = math.pi if vx < 0 else 0.0
    return Target(
        track, gap + 2.25, y, vx, 0.0, ax, 0.0, 4.5, 1.9, heading, ObjectClass.CAR, motion, gap
    )


# Table 3, high risk. Oncoming: its edge nearest the ego lane 1 m across the centre line
# (y = 1.75 - 1.0 = 0.75, centre 1.70), at TTC^-1 = (16.7 + 16.7) / 66.7 = 0.5.
TABLE3 = {
    "front_car_brake": (25.0, (_car(1, 26.0, 0.0, 16.7, -7.0, MotionClass.EMERGENCY_BRAKING),), 1),
    "pedestrian": (
        22.2,
        (
            Target(
                2,
                30.3,
                -2.0,
                0.0,
                1.4,
                0.0,
                0.0,
                0.4,
                0.6,
                math.pi / 2,
                ObjectClass.PEDESTRIAN,
                MotionClass.CROSSING,
                30.0,
            ),
        ),
        1,
    ),
    "oncoming": (16.7, (_car(3, 66.7, 1.70, -16.7, 0.0, MotionClass.ONCOMING),), -1),
}
ROAD = RoadInfo(3.5, 1, 0, 1.0)


def _rect(cx, cy, heading, front, rear, width):
    """Corners (..., 4, 2) of rectangles about (cx, cy) with these extents along heading."""
    c, s = np.cos(heading), np.sin(heading)
    pts = []
    for fx, fy in (
        (front, width / 2),
        (front, -width / 2),
        (-rear, -width / 2),
        (-rear, width / 2),
    ):
        pts.append(np.stack([cx + fx * c - fy * s, cy + fx * s + fy * c], axis=-1))
    return np.stack(pts, axis=-2)


def _separation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Separating-axis distance of two rectangles per time (> 0: apart, <= 0: overlapping)."""
    best = np.full(a.shape[0], -np.inf)
    for poly in (a, b):
        for i in range(2):
            edge = poly[:, i + 1] - poly[:, i]
            axis = np.stack([-edge[:, 1], edge[:, 0]], axis=-1)
            axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
            pa = np.einsum("tkd,td->tk", a, axis)
            pb = np.einsum("tkd,td->tk", b, axis)
            gap = np.maximum(pb.min(1) - pa.max(1), pa.min(1) - pb.max(1))
            best = np.maximum(best, gap)
    return best


def min_clearance(plan: Plan, targets: tuple[Target, ...]) -> float:
    """Smallest separation of the ego's rectangle along the plan and each predicted obstacle.

    Sampled every 1 ms; y from a cubic Hermite spline through (y, v_y), x from a cubic spline in
    t. The ego's heading is the direction of that path, atan2(dy/dt, dx/dt), not the planner's
    `heading` (its own kinematic-car yaw), so the check rests on the path's geometry alone.
    The obstacles move as constant acceleration until standstill and constant lateral speed.
    """
    t = np.arange(plan.t[0], plan.t[-1], 1e-3)
    y_path = CubicHermiteSpline(plan.t, plan.y, plan.vy)
    x_path = CubicSpline(plan.t, plan.x)
    y, x = y_path(t), x_path(t)
    heading = np.arctan2(y_path(t, 1), x_path(t, 1))
    ego = _rect(x, y, heading, VEHICLE.cg_to_front, VEHICLE.cg_to_rear, VEHICLE.width)
    tau = t - plan.t[0]
    worst = math.inf
    for tg in targets:
        t_move = np.minimum(tau, -tg.vx / tg.ax) if tg.vx * tg.ax < 0 else tau
        ox = tg.x + tg.vx * t_move + 0.5 * tg.ax * t_move**2
        oy = tg.y + tg.vy * tau
        ob = _rect(ox, oy, np.full_like(tau, tg.heading), tg.length / 2, tg.length / 2, tg.width)
        worst = min(worst, float(_separation(ego, ob).min()))
    return worst


def _inside_corridor(plan: Plan) -> bool:
    return bool(
        np.all(plan.y >= plan.corridor_min - 1e-3) and np.all(plan.y <= plan.corridor_max + 1e-3)
    )


@pytest.mark.req("CA-PLN-008", "CA-PLN-007")
@pytest.mark.parametrize("case", sorted(TABLE3))
def test_table3_high_risk_cases(case: str) -> None:
    speed, targets, side = TABLE3[case]
    planner = EvasionPlannerQP(PlannerConfig(), VEHICLE)
    result = planner.plan(ego_state(speed, VEHICLE), targets, ROAD)
    assert result.feasible, result.reason
    plan = result.plan
    assert plan.side == side
    assert _inside_corridor(plan)
    assert min_clearance(plan, targets) > 0.0
    assert np.abs(plan.ay).max() <= PlannerConfig().ay_share * G


@pytest.mark.req("CA-PLN-007")
def test_random_scenario_paths_inside_corridor_and_clear() -> None:
    planner = EvasionPlannerQP(PlannerConfig(), VEHICLE)
    for kind, ego, targets, road in problems()[::3]:
        result = planner.plan(ego, targets, road)
        assert result.feasible, (kind, result.reason)
        assert _inside_corridor(result.plan), kind
        assert min_clearance(result.plan, targets) > 0.0, kind


def _clarabel_feasible(lower: np.ndarray, upper: np.ndarray, dt: float) -> bool:
    """Feasibility of the box-bounded exact piecewise-jerk dynamics, written out here."""
    n = lower.shape[0]
    rows, cols, vals = [], [], []
    for k in range(n - 1):
        for r, terms in enumerate(
            (
                [
                    (4 * (k + 1), 1.0),
                    (4 * k, -1.0),
                    (4 * k + 1, -dt),
                    (4 * k + 2, -(dt**2) / 2),
                    (4 * k + 3, -(dt**3) / 6),
                ],
                [
                    (4 * (k + 1) + 1, 1.0),
                    (4 * k + 1, -1.0),
                    (4 * k + 2, -dt),
                    (4 * k + 3, -(dt**2) / 2),
                ],
                [(4 * (k + 1) + 2, 1.0), (4 * k + 2, -1.0), (4 * k + 3, -dt)],
            )
        ):
            for c, v in terms:
                rows.append(3 * k + r)
                cols.append(c)
                vals.append(v)
    m = 3 * (n - 1)
    eye = sp.identity(4 * n, format="csc")
    a = sp.vstack([sp.csc_matrix((vals, (rows, cols)), shape=(m, 4 * n)), eye, -eye], format="csc")
    b = np.concatenate([np.zeros(m), upper.ravel(), -lower.ravel()])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    p = sp.diags(np.tile([0.0, 1.0, 1.0, 0.1], n), format="csc")
    sol = clarabel.DefaultSolver(
        p,
        np.zeros(4 * n),
        a,
        b,
        [clarabel.ZeroConeT(m), clarabel.NonnegativeConeT(8 * n)],
        settings,
    ).solve()
    assert str(sol.status) in ("Solved", "PrimalInfeasible"), sol.status
    return str(sol.status) == "Solved"


@pytest.mark.req("CA-PLN-012", "CA-PLN-009")
def test_every_feasible_bench_problem_is_solved() -> None:
    """Each open evasion of the bench's problems: OSQP solves it iff clarabel finds it feasible."""
    config = PlannerConfig()
    planner = EvasionPlannerQP(config, VEHICLE)
    cases = problems()
    assert len(cases) >= 200
    for kind, ego, targets, road in cases:
        result = planner.plan(ego, targets, road)
        start = planner._start_from(ego)
        any_feasible = False
        for cand in planner.candidates:
            if cand.corridor.blocked:
                continue  # no y satisfies the bounds at some sample: infeasible by inspection
            lower, upper = planner._bounds(start, cand.corridor, road.mu_estimate)
            feasible = _clarabel_feasible(lower, upper, config.dt)
            assert (cand.solution is not None) == feasible, (kind, cand.kind, cand.reason)
            any_feasible |= feasible
        assert result.feasible == any_feasible


@pytest.mark.req("CA-PLN-009")
def test_no_path_gives_the_reason() -> None:
    planner = EvasionPlannerQP(PlannerConfig(), VEHICLE)
    # too close: 6 m at 25 m/s
    result = planner.plan(
        ego_state(25.0, VEHICLE), (_car(1, 6.0, 0.0, 0.0, 0.0, MotionClass.STATIONARY),), ROAD
    )
    assert not result.feasible and result.plan is None
    assert "cannot move" in result.reason or "closes" in result.reason
    start = planner._start_from(ego_state(25.0, VEHICLE))
    for cand in planner.candidates:  # what the pre-check refuses, clarabel finds infeasible
        if not cand.corridor.blocked:
            lower, upper = planner._bounds(start, cand.corridor, ROAD.mu_estimate)
            assert not _clarabel_feasible(lower, upper, PlannerConfig().dt), cand.reason
    # the only other lane is taken by a car alongside
    beside = Target(
        2,
        -VEHICLE.cg_to_front,
        3.5,
        20.0,
        0.0,
        0.0,
        0.0,
        4.5,
        1.9,
        0.0,
        ObjectClass.CAR,
        MotionClass.SAME_DIRECTION,
        -2.25,
    )
    lead = _car(1, 40.0, 0.0, 0.0, 0.0, MotionClass.STATIONARY)
    result = planner.plan(ego_state(20.0, VEHICLE), (lead, beside), ROAD)
    assert not result.feasible and "tracks [1, 2]" in result.reason
    slow = planner.plan(ego_state(2.0, VEHICLE), (lead,), ROAD)
    assert not slow.feasible and "min_speed" in slow.reason


@pytest.mark.req("CA-PLN-006")
def test_friction_share_and_circle_left_to_braking() -> None:
    config = PlannerConfig()
    planner = EvasionPlannerQP(config, VEHICLE)
    speed, targets, _ = TABLE3["front_car_brake"]
    mu = 0.3  # low enough that the friction limit binds
    result = planner.plan(
        ego_state(speed, VEHICLE), targets, dataclasses.replace(ROAD, mu_estimate=mu)
    )
    assert result.feasible, result.reason
    sol = next(c.solution for c in planner.candidates if c.solution is not None)
    assert np.abs(sol.states[:, 2]).max() <= config.ay_share * mu * G + 1e-3
    plan = result.plan
    assert np.abs(plan.ay).max() <= config.ay_share * mu * G + 0.05  # the CG's, to ~lr*th'^2
    assert np.abs(sol.states[:, 2]).max() > 0.6 * config.ay_share * mu * G  # the limit binds
    a_lat = np.abs(plan.ay).max()
    assert planner.ax_limit(plan, mu) == pytest.approx(math.sqrt((mu * G) ** 2 - a_lat**2))
    t_mid = float(plan.t[10])
    assert planner.ax_limit(plan, mu, t_mid) == pytest.approx(
        math.sqrt((mu * G) ** 2 - plan.ay[10] ** 2)
    )
    with pytest.raises(ValueError, match="mu"):
        planner.ax_limit(plan, 0.0)


@pytest.mark.req("CA-PLN-010")
def test_replan_is_continuous_and_held_between_periods() -> None:
    config = PlannerConfig()
    planner = EvasionPlannerQP(config, VEHICLE)
    speed, targets, _ = TABLE3["front_car_brake"]
    ego = ego_state(speed, VEHICLE)
    first = planner.plan(ego, targets, ROAD).plan
    early = advance(ego, first, 0.05, VEHICLE)
    held = planner.replan(early, targets, ROAD, first)
    assert held.plan is first
    later = advance(ego, first, config.replan_period, VEHICLE)
    moved = tuple(
        dataclasses.replace(tg, x=tg.x + tg.vx * 0.1 + 0.5 * tg.ax * 0.01, vx=tg.vx + tg.ax * 0.1)
        for tg in targets
    )
    again = planner.replan(later, moved, ROAD, first)
    assert again.feasible, again.reason
    second = again.plan
    assert second.t[0] == later.t and second.side == first.side
    assert second.y[-1] == pytest.approx(first.y[-1], abs=2 * config.end_tolerance)
    k = int(round(config.replan_period / config.dt))
    for field in ("y", "vy", "heading"):
        assert getattr(second, field)[0] == pytest.approx(getattr(first, field)[k], abs=1e-9)
    # the CG's a_y also holds lr * yaw acceleration, which the new plan's first jerk sets
    assert second.ay[0] == pytest.approx(first.ay[k], abs=1e-3)
    assert _inside_corridor(second) and min_clearance(second, moved) > 0.0
    # a plan the planner did not keep (after reset) is continued from the measured state
    planner.reset()
    cold = planner.replan(later, moved, ROAD, first)
    assert cold.feasible and cold.plan.side == first.side
    assert cold.plan.y[0] == pytest.approx(later.y, abs=1e-9)


@pytest.mark.req("CA-PLN-011", "CA-PLN-005")
def test_plan_contents_and_determinism() -> None:
    config = PlannerConfig()
    planner = EvasionPlannerQP(config, VEHICLE)
    speed, targets, _ = TABLE3["pedestrian"]
    ego = dataclasses.replace(ego_state(speed, VEHICLE), t=12.5)
    plan = planner.plan(ego, targets, ROAD).plan
    assert plan.t[0] == 12.5 and np.allclose(np.diff(plan.t), config.dt)
    assert plan.hazard_windows and plan.hazard_windows[0][2] == 2
    assert 12.5 < plan.hazard_windows[0][0] < plan.hazard_windows[0][1]
    # the rear axle (CG minus lr along the heading) moves at the ego's speed with that heading
    xa = plan.x - VEHICLE.lr * np.cos(plan.heading)
    ya = plan.y - VEHICLE.lr * np.sin(plan.heading)
    assert np.allclose(np.diff(xa), speed * config.dt, atol=1e-9)
    slope = np.gradient(ya, xa)
    assert np.abs(np.arctan(slope) - plan.heading)[1:-1].max() < 3e-3
    rate = np.gradient(plan.heading, plan.t)
    speed_a = speed / np.cos(plan.heading)
    assert np.abs(rate - plan.curvature * speed_a)[1:-1].max() < 0.02
    for other in TABLE3.values():
        planner.plan(ego_state(other[0], VEHICLE), other[1], ROAD)
    again = planner.plan(ego, targets, ROAD).plan
    for f in ("t", "x", "y", "vy", "ay", "heading", "curvature", "corridor_min", "corridor_max"):
        assert np.array_equal(getattr(plan, f), getattr(again, f)), f


@pytest.mark.req("CA-PLN-011")
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("dt", 0.0),
        ("horizon", -1.0),
        ("ay_share", 1.5),
        ("vy_max", math.nan),
        ("end_tolerance", -0.1),
        ("heading_max", 2.0),
        ("qp_max_iter", 0),
    ],
)
def test_config_refuses_bad_values(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        PlannerConfig(**{field: value})


@pytest.mark.req("CA-PLN-009")
def test_bad_road_input_is_refused() -> None:
    planner = EvasionPlannerQP(PlannerConfig(), VEHICLE)
    ego = EgoState(0.0, 0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="lane_width"):
        planner.plan(ego, (), RoadInfo(0.0, 1, 0, 1.0))
    with pytest.raises(ValueError, match="mu_estimate"):
        planner.plan(ego, (), RoadInfo(3.5, 1, 0, -1.0))
