"""Kinematic closed loop for the controller's wiring: fakes for planning and control, actors.

Shared by the controller-core, hand-back and traffic-transition tests: a kinematic ego whose
brake acts after tau1 and builds up over tau2, other road users on straight lines, and fakes that
record what the controller asks of planning, lateral and longitudinal control.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from controller.core import Controller
from controller.decision import DecisionConfig
from controller.tracking import TrackingConfig
from controller.types import (
    ActuatorCommand,
    ControllerInput,
    Diagnostics,
    DriverInput,
    EgoState,
    LateralOutput,
    Mode,
    MotionClass,
    ObjectClass,
    Plan,
    PlanResult,
    RoadInfo,
    SensedObject,
    Target,
)
from controller.vehicle import VehicleConfig

VEHICLE = VehicleConfig()
CFG = DecisionConfig()
ROAD = RoadInfo(lane_width=3.5, lanes_left=1, lanes_right=0, mu_estimate=1.0)
DT = 0.01


def stopped_car(gap: float, ahead: float = 2.25) -> Target:
    """A stopped 4.5 x 1.9 m car in the ego lane, its near face `gap` ahead; its centre at
    gap + `ahead` in the frame the caller measures x in (half its length: from the bumper)."""
    return Target(
        1, gap + ahead, 0.0, 0.0, 0.0, 0.0, 0.0, 4.5, 1.9, 0.0, ObjectClass.CAR,
        MotionClass.STATIONARY, gap,
    )  # fmt: skip


def lane_change(ego: EgoState, y_end: float, duration: float = 3.0) -> Plan:
    """A smooth (cosine) lane change from the ego's y to ``y_end`` at the ego's speed."""
    t_rel = np.arange(0.0, duration + 1e-9, 0.1)
    s = np.clip(t_rel / (0.8 * duration), 0.0, 1.0)
    y = ego.y + (y_end - ego.y) * 0.5 * (1.0 - np.cos(math.pi * s))
    vy = np.gradient(y, t_rel)
    ay = np.gradient(vy, t_rel)
    return Plan(
        t=ego.t + t_rel, x=ego.x + ego.vx * t_rel, y=y, vy=vy, ay=ay,
        heading=np.arctan2(vy, ego.vx), curvature=np.zeros_like(y), side=1,
        corridor_min=np.full_like(y, -1.75), corridor_max=np.full_like(y, 5.25),
    )  # fmt: skip


class FakePlanner:
    """Plans one lane change to the left lane (later calls return it again) or says there is no
    path; records its calls. It keeps no memory of a plan, so a replan plans afresh."""

    def __init__(self, feasible: bool = True) -> None:
        self.feasible = feasible
        self.calls: list[tuple[float, tuple]] = []
        self.resets = 0
        self._plan: Plan | None = None

    def plan(self, ego, targets, road) -> PlanResult:
        self.calls.append((ego.t, targets))
        if not self.feasible:
            return PlanResult(False, "fake: both sides blocked")
        if self._plan is None:
            self._plan = lane_change(ego, road.lane_width)
        return PlanResult(True, "fake lane change", self._plan)

    def replan(self, ego, targets, road, previous) -> PlanResult:
        return self.plan(ego, targets, road)

    def reset(self) -> None:
        self.resets += 1
        self._plan = None


class FakeReplanner(FakePlanner):
    """Continues the previous plan on a replan, as the QP planner does; records those calls."""

    def __init__(self) -> None:
        super().__init__(True)
        self.replans: list[float] = []

    def replan(self, ego, targets, road, previous) -> PlanResult:
        self.replans.append(ego.t)
        return PlanResult(True, "fake replan", previous)


class FakeLateral:
    """Records the plan it is given; steers by a proportional law on the lateral error."""

    def __init__(self) -> None:
        self.plans: list[Plan] = []
        self.resets = 0

    def step(self, ego: EgoState, plan: Plan, mu: float | None = None) -> LateralOutput:
        self.plans.append(plan)
        error = ego.y - float(np.interp(ego.t, plan.t, plan.y))
        return LateralOutput(
            steering_wheel_angle=-0.5 * error, lateral_error=error, heading_error=0.0
        )

    def reset(self) -> None:
        self.resets += 1


class FakeLongitudinal:
    """Brake demand = -a_target, drive torque = 100 N m per m/s^2; records its calls."""

    def __init__(self) -> None:
        self.calls: list[tuple[float, float]] = []
        self.resets = 0

    def step(self, ego: EgoState, a_target: float, ax_limit: float) -> tuple[float, float]:
        self.calls.append((a_target, ax_limit))
        return max(-a_target, 0.0), 100.0 * max(a_target, 0.0)

    def reset(self) -> None:
        self.resets += 1


@dataclasses.dataclass
class Actor:
    """Another road user: footprint centre, speed along its heading, braking from t_brake."""

    id: int
    x: float
    y: float
    speed: float
    heading: float = 0.0
    length: float = 4.5
    width: float = 1.9
    cls: ObjectClass = ObjectClass.CAR
    decel: float = 0.0
    t_brake: float = math.inf
    visible_from: float = 0.0  # s
    visible_until: float = math.inf  # s

    def at(self, t: float) -> tuple[float, float, float]:
        """x, y and speed at t."""
        tb = min(max(t - self.t_brake, 0.0), self.speed / self.decel if self.decel else 0.0)
        s = self.speed * min(t, self.t_brake) + self.speed * tb - 0.5 * self.decel * tb * tb
        v = self.speed - self.decel * tb
        if t > self.t_brake:
            s += v * max(t - self.t_brake - tb, 0.0)
        return self.x + s * math.cos(self.heading), self.y + s * math.sin(self.heading), v


@dataclasses.dataclass
class Run:
    t: list[float]
    commands: list[ActuatorCommand]
    diagnostics: list[Diagnostics]
    ego: list[EgoState]
    gaps: list[float]

    def modes(self) -> list[Mode]:
        return [d.mode for d in self.diagnostics]

    def sequence(self) -> list[Mode]:
        """Distinct consecutive modes after the tracks' birth (normal until they are confirmed)."""
        birth = TrackingConfig().confirm_hits - 1
        m = self.modes()
        assert m[:birth] == [Mode.NORMAL] * birth
        m = m[birth:]
        return [x for i, x in enumerate(m) if i == 0 or x is not m[i - 1]]

    def first(self, mode: Mode) -> int:
        return self.modes().index(mode)


def simulate(
    controller: Controller,
    actors: list[Actor],
    v0: float,
    duration: float,
    driver: Callable[[float], DriverInput] = lambda t: DriverInput(),
    road: RoadInfo = ROAD,
    lateral: FakeLateral | None = None,
) -> Run:
    """Kinematic ego: the brake acts after tau1 and builds up over tau2; steering follows the
    plan the lateral tracker was last given (ideal tracking); no drive below the speed held."""
    x, y, yaw, v = -VEHICLE.cg_to_front, 0.0, 0.0, v0
    decel, demands, ax = 0.0, [], 0.0
    run = Run([], [], [], [], [])
    swa = 0.0
    for k in range(int(round(duration / DT)) + 1):
        t = k * DT
        ego = EgoState(
            t=t, x=x, y=y, yaw=yaw, vx=v, vy=0.0, yaw_rate=0.0, ax=ax, ay=0.0,
            road_wheel_angle=swa / VEHICLE.steering_ratio, steering_wheel_angle=swa,
        )  # fmt: skip
        bx, by = x + VEHICLE.cg_to_front * math.cos(yaw), y + VEHICLE.cg_to_front * math.sin(yaw)
        c, s = math.cos(yaw), math.sin(yaw)
        objects = []
        for a in actors:
            if a.visible_from <= t < a.visible_until:
                px, py, va = a.at(t)
                vx_, vy_ = va * math.cos(a.heading), va * math.sin(a.heading)
                dx, dy = px - bx, py - by
                objects.append(
                    SensedObject(
                        id=a.id,
                        t_measured=t,
                        x=c * dx + s * dy,
                        y=-s * dx + c * dy,
                        vx=c * vx_ + s * vy_,
                        vy=-s * vx_ + c * vy_,
                        length=a.length,
                        width=a.width,
                        heading=a.heading - yaw,
                        cls=a.cls,
                    )  # fmt: skip
                )
        calls_before = len(lateral.plans) if lateral else 0
        cmd, diag = controller.step(ControllerInput(ego, tuple(objects), road, driver(t)))
        run.t.append(t)
        run.commands.append(cmd)
        run.diagnostics.append(diag)
        run.ego.append(ego)
        primary = actors[0].at(t)[0] - 0.5 * actors[0].length if actors else math.inf
        run.gaps.append(primary - bx)
        demands.append(cmd.brake_decel)
        lag = int(round(CFG.tau1 / DT))
        delayed = demands[-1 - lag] if len(demands) > lag else 0.0
        rate = 4.0 / CFG.tau2 * DT
        decel += min(max(delayed - decel, -rate), rate)
        v_new = max(v - decel * DT, 0.0)
        ax = (v_new - v) / DT
        x += 0.5 * (v + v_new) * DT
        v = v_new
        swa = cmd.steering_wheel_angle
        if lateral and len(lateral.plans) > calls_before and v > 0.0:
            plan = lateral.plans[-1]
            y = float(np.interp(t + DT, plan.t, plan.y))
            yaw = float(np.interp(t + DT, plan.t, plan.heading))
    return run


def make(planner=None, decision: DecisionConfig = CFG):
    planner = planner or FakePlanner()
    lateral, longitudinal = FakeLateral(), FakeLongitudinal()
    controller = Controller(
        decision=decision, tracking=TrackingConfig(), planner=planner, lateral=lateral,
        longitudinal=longitudinal, vehicle=VEHICLE,
    )  # fmt: skip
    return controller, planner, lateral, longitudinal


def lead_at(gap: float, speed: float, **kw) -> Actor:
    """A car whose rear face is ``gap`` ahead of the ego's front bumper (at x = 0)."""
    return Actor(id=7, x=gap + 2.25, y=0.0, speed=speed, **kw)


def stop_at_7(v: float) -> float:
    """The fakes' stopping distance from v at 7 m/s^2 after a 0.5 s delay (m)."""
    return 0.5 * v + v**2 / 14.0


def second_car_revealed(planner) -> Run:
    """2 s of the ego at 20 m/s on a car stopped 8 m inside its 7 m/s^2 stopping distance, with
    a second stopped car in the left lane, 15 m beyond it, reported from 0.5 s on (revealed
    during the evasion), driven by `planner`."""
    obstacle = lead_at(stop_at_7(20.0) - 8.0, 0.0)
    second = Actor(id=9, x=obstacle.x + 15.0, y=3.5, speed=0.0, visible_from=0.5)
    controller, _, lateral, _ = make(planner)
    return simulate(controller, [obstacle, second], 20.0, 2.0, lateral=lateral)
