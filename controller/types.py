"""Values the controller exchanges with the loop that runs it (MIL bench, SIL, a vehicle).

The controller talks only in these types; it never sees the plant, the FMU or the bench.
Frames: road frame x along the road, y = 0 at the ego lane's centre (left positive), yaw
counter-clockwise (ISO 8855). SI units, angles in rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np


class Mode(StrEnum):
    """The multi-level decision's modes (paper Fig. 6)."""

    NORMAL = "normal"
    WARNING = "warning"
    BRAKE = "brake"  # emergency braking at a_min
    FULL_BRAKE = "full_brake"  # braking at a_max once L <= L_s
    STEER = "steer"  # emergency steering along a planned path
    PRECRASH = "precrash"  # no feasible path: maximum braking
    DRIVER = "driver"  # the driver intervened: system hands back control


class ObjectClass(StrEnum):
    CAR = "car"
    TRUCK = "truck"
    PEDESTRIAN = "pedestrian"
    CYCLIST = "cyclist"
    OBJECT = "object"


class MotionClass(StrEnum):
    """How a target moves relative to the ego lane (paper Table 1 and section 2.2)."""

    STATIONARY = "stationary"
    SAME_DIRECTION = "same_direction"
    EMERGENCY_BRAKING = "emergency_braking"
    ONCOMING = "oncoming"
    CROSSING = "crossing"


@dataclass(frozen=True)
class EgoState:
    """The ego's measured state. Position is the centre of gravity in the road frame."""

    t: float
    x: float
    y: float
    yaw: float
    vx: float  # body-frame longitudinal speed
    vy: float  # body-frame lateral speed
    yaw_rate: float
    ax: float  # body-frame accelerations as an IMU sees them (no gravity)
    ay: float
    road_wheel_angle: float  # mean front road-wheel angle
    steering_wheel_angle: float


@dataclass(frozen=True)
class SensedObject:
    """One entry of the sensor's object list.

    Position is the object's footprint centre relative to the ego's front-bumper centre, in
    the ego's body axes; velocity is over ground, in the ego's body axes; `t_measured` is when
    the measurement was taken (earlier than the cycle time when the sensor has latency).
    """

    id: int
    t_measured: float
    x: float
    y: float
    vx: float
    vy: float
    length: float
    width: float
    heading: float  # relative to the ego's yaw
    cls: ObjectClass


@dataclass(frozen=True)
class RoadInfo:
    """What the controller knows of the road (map or lane detection) and the friction estimate."""

    lane_width: float
    lanes_left: int
    lanes_right: int
    mu_estimate: float

    def lane_index(self, y: float) -> int:
        """Index of the lane containing `y` (0 the initial ego lane, left positive)."""
        return min(max(round(y / self.lane_width), -self.lanes_right), self.lanes_left)


@dataclass(frozen=True)
class DriverInput:
    """The driver's own inputs, read to detect an override."""

    steer_torque: float = 0.0  # N m at the steering wheel
    brake_pedal: float = 0.0  # 0..1
    accel_pedal: float = 0.0  # 0..1


@dataclass(frozen=True)
class ControllerInput:
    """Everything the controller receives in one cycle."""

    ego: EgoState
    objects: tuple[SensedObject, ...]
    road: RoadInfo
    driver: DriverInput = DriverInput()


@dataclass(frozen=True)
class ActuatorCommand:
    """What the controller asks of the vehicle; held by the loop until the next cycle."""

    steering_wheel_angle: float
    brake_decel: float  # m/s^2, >= 0
    drive_torque: float  # N m at the driven axle


@dataclass(frozen=True)
class Target:
    """A tracked object as the decision and the planner see it (road frame, footprint centre)."""

    track_id: int
    x: float
    y: float
    vx: float
    vy: float
    ax: float
    ay: float
    length: float
    width: float
    heading: float
    cls: ObjectClass
    motion: MotionClass
    gap: float  # ego front bumper to the object's nearest face, along the road
    ax_sigma: float = 0.0  # m/s^2, 1-sigma uncertainty of ax (large at track birth)


@dataclass(frozen=True)
class Plan:
    """An evasive path, sampled in time; what tracking follows and the bench plots.

    `side` is +1 for an evasion to the left, -1 to the right. `corridor_min`/`corridor_max`
    are the drivable area's bounds per sample; `hazard_windows` are (t_start, t_end, track_id).
    A lane-keeping reference is a Plan with constant y and side 0. All samples describe the
    ego's centre of gravity; `heading` is the yaw of the planner's kinematic car (no rear slip),
    so tracking measures its heading error against the direction of the path instead.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    vy: np.ndarray
    ay: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    side: int
    corridor_min: np.ndarray
    corridor_max: np.ndarray
    hazard_windows: tuple[tuple[float, float, int], ...] = ()
    ax: np.ndarray | None = None  # m/s^2, acceleration demand along the road (None: none)


@dataclass(frozen=True)
class PlanResult:
    """The planner's answer: a feasible plan, or no path with the reason."""

    feasible: bool
    reason: str
    plan: Plan | None = None


class EvasionPlanner(Protocol):
    """What the decision layer needs of the planner (`controller.planner`; unit tests fake it).

    `plan` starts an evasion from the current state; `replan` continues `previous` (a plan this
    planner returned) from the current state; `reset` forgets everything between runs. Plan
    times are absolute, on the clock of `EgoState.t`.
    """

    def plan(self, ego: EgoState, targets: tuple[Target, ...], road: RoadInfo) -> PlanResult: ...

    def replan(
        self, ego: EgoState, targets: tuple[Target, ...], road: RoadInfo, previous: Plan
    ) -> PlanResult: ...

    def reset(self) -> None: ...


@dataclass(frozen=True)
class LateralOutput:
    steering_wheel_angle: float
    lateral_error: float  # ego CG minus path, normal to the path, m
    heading_error: float  # ego yaw minus the direction of the CG path, rad


class LateralTracker(Protocol):
    """Path tracking: follows a Plan, returns the steering-wheel angle command; `mu` is the
    road's estimated friction (a tracker may bound its command by it)."""

    def step(self, ego: EgoState, plan: Plan, mu: float | None = None) -> LateralOutput: ...

    def reset(self) -> None: ...


class LongitudinalTracker(Protocol):
    """Longitudinal control: target acceleration (negative when braking) to actuators.

    `ax_limit` is the longitudinal share of the friction circle left by the planner (m/s^2).
    Returns (brake_decel >= 0, drive_torque).
    """

    def step(self, ego: EgoState, a_target: float, ax_limit: float) -> tuple[float, float]: ...

    def reset(self) -> None: ...


@dataclass(frozen=True)
class Diagnostics:
    """What each cycle decided and why; the bench records and plots it."""

    mode: Mode
    reason: str
    target_id: int | None = None
    gap: float | None = None
    L_w: float | None = None
    L_b: float | None = None
    L_s: float | None = None
    ttc_inv: float | None = None
    a_target: float = 0.0
    lateral_error: float = 0.0
    heading_error: float = 0.0
    plan: Plan | None = None
    extra: dict[str, float] = field(default_factory=dict)
