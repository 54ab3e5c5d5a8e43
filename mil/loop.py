"""The co-simulation master: plant FMU, other road users, sensor, driver and controller in one loop.

Time advances in fixed communication steps `h` (default 10 ms). At each communication point t_k:
1. the ego state is the plant's output at t_k; each actor's gap is taken and its events and
   reveal evaluated (so an event fires at the first communication point at or past its trigger);
2. if the controller is due (every `controller_period`, default 10 ms = 100 Hz), the sensor
   measures and the controller turns the object list into a new actuator command;
3. the command (plus any driver pedal) is held constant over [t_k, t_k + h]: sample-and-hold, an
   input set at t_k applies over the whole next step, and between controller cycles the last
   command is held;
4. the plant steps by h (its own internal step is 1 ms), the actors advance exactly by h, and the
   collision monitor checks the interval at 1 ms.
Every sample is recorded: row k holds the state at t_k, the command applied from t_k and the
diagnostics of the latest controller cycle. Nothing here reads a clock or an unseeded random
source, so the same inputs give bit-identical recordings.
"""

from __future__ import annotations

import copy
import gc
import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from common.errors import UserError
from controller.types import (
    ActuatorCommand,
    ControllerInput,
    Diagnostics,
    DriverInput,
    EgoState,
    Mode,
    ObjectClass,
    Plan,
    RoadInfo,
    SensedObject,
)
from mil.collision import CollisionMonitor, Contact, EgoSample
from mil.ego_measurement import ego_state, friction_estimate
from mil.scenario import Scenario
from models.actors import Actor, EgoView
from models.driver import Driver
from models.sensor import Detection, EgoPose, Sensor

MODE_CODES: dict[Mode, int] = {m: i for i, m in enumerate(Mode)}
MODE_LEGEND = ", ".join(f"{i} {m.value}" for m, i in MODE_CODES.items())


@dataclass(frozen=True)
class Channel:
    name: str
    unit: str
    description: str


EGO_CHANNELS: tuple[Channel, ...] = (
    Channel("t", "s", "simulation time"),
    Channel("x", "m", "ego centre of gravity, road x"),
    Channel("y", "m", "ego centre of gravity, road y (left positive)"),
    Channel("yaw", "rad", "ego yaw angle"),
    Channel("vx", "m/s", "ego longitudinal speed, body frame"),
    Channel("vy", "m/s", "ego lateral speed, body frame"),
    Channel("yaw_rate", "rad/s", "ego yaw rate"),
    Channel("ax", "m/s^2", "ego longitudinal acceleration, body frame (IMU, no gravity)"),
    Channel("ay", "m/s^2", "ego lateral acceleration, body frame (IMU, no gravity)"),
    Channel("road_wheel_angle", "rad", "mean front road-wheel angle"),
    Channel("steering_wheel_angle", "rad", "steering-wheel angle (plant)"),
    Channel("side_slip", "rad", "ego side-slip angle at the centre of gravity"),
    Channel("x_front", "m", "ego front-bumper centre, road x"),
    Channel("mu", "1", "road friction under the ego's front axle"),
    Channel("cmd_steering_wheel_angle", "rad", "controller command: steering-wheel angle"),
    Channel("cmd_brake_decel", "m/s^2", "controller command: brake deceleration demand"),
    Channel("cmd_drive_torque", "N m", "controller command: drive torque at the driven axle"),
    Channel("brake_decel", "m/s^2", "brake deceleration demand applied to the plant"),
    Channel("drive_torque", "N m", "drive torque applied to the plant"),
    Channel("driver_steer_torque", "N m", "driver's steering torque"),
    Channel("driver_brake_pedal", "1", "driver's brake pedal, 0..1"),
    Channel("mode", "1", f"controller mode: {MODE_LEGEND}"),
    Channel("a_target", "m/s^2", "controller's target acceleration (negative when braking)"),
    Channel("target_id", "1", "id of the selected target (NaN: none)"),
    Channel("gap", "m", "controller's gap to the selected target (NaN: none)"),
    Channel("L_w", "m", "warning distance L_w (NaN: no target)"),
    Channel("L_b", "m", "braking-trigger distance L_b (NaN: no target)"),
    Channel("L_s", "m", "braking minimum safety distance L_s (NaN: no target)"),
    Channel("ttc_inv", "1/s", "inverse time to collision (NaN: no target)"),
    Channel("lateral_error", "m", "path-tracking lateral error"),
    Channel("heading_error", "rad", "path-tracking heading error"),
    Channel("n_objects", "1", "objects in the sensor's list this cycle"),
)


_WHEELS = ("fl", "fr", "rl", "rr")
_PLANT_SCALARS = (
    ("roll", "rad", "sprung-body roll angle (positive: right side down)"),
    ("pitch", "rad", "sprung-body pitch angle (positive: nose down)"),
    ("heave", "m", "sprung-body vertical displacement from static equilibrium"),
    ("brake_decel_level", "m/s^2", "deceleration level the brake system has built up"),
)
_PLANT_WHEELS = (
    ("wheel_speed", "rad/s", "wheel spin rate"),
    ("fz", "N", "vertical tire force"),
    ("slip_ratio", "1", "longitudinal slip ratio"),
    ("slip_angle", "rad", "tire slip angle"),
    ("fx", "N", "longitudinal tire force, wheel frame"),
    ("fy", "N", "lateral tire force, wheel frame"),
    ("brake_torque", "N m", "brake torque after ABS"),
)


def plant_channels(outputs: Any) -> tuple[tuple[str, int | None, Channel], ...]:
    """The plant's further outputs that `outputs` has: (attribute, wheel index, channel)."""
    out: list[tuple[str, int | None, Channel]] = []
    for attr, unit, text in _PLANT_SCALARS:
        if hasattr(outputs, attr):
            out.append((attr, None, Channel(attr, unit, f"plant: {text}")))
    for attr, unit, text in _PLANT_WHEELS:
        if hasattr(outputs, attr):
            for i, w in enumerate(_WHEELS):
                out.append((attr, i, Channel(f"{attr}_{w}", unit, f"plant: {text}, {w.upper()}")))
    return tuple(out)


def actor_channels(name: str) -> tuple[Channel, ...]:
    return (
        Channel(f"{name}.x", "m", f"{name}: footprint centre, road x"),
        Channel(f"{name}.y", "m", f"{name}: footprint centre, road y"),
        Channel(f"{name}.heading", "rad", f"{name}: heading"),
        Channel(f"{name}.speed", "m/s", f"{name}: speed along its heading"),
        Channel(f"{name}.vy", "m/s", f"{name}: velocity over ground, road y"),
        Channel(f"{name}.gap", "m", f"{name}: gap from the ego front bumper to its nearest face"),
        Channel(f"{name}.revealed", "1", f"{name}: 1 once no longer occluded"),
        Channel(f"{name}.detected", "1", f"{name}: 1 when in this cycle's object list"),
    )


@dataclass(frozen=True)
class LoopConfig:
    step: float = 0.01  # communication step, s
    controller_period: float = 0.01  # s, a whole multiple of step
    collision_step: float = 0.001  # s
    stop_on_collision: bool = True  # nothing after a contact is physical


@dataclass(frozen=True)
class EgoGeometry:
    """What the bench needs of the ego's shape: footprint and where the CG and axles sit."""

    length: float
    width: float
    cg_to_front: float  # CG to front bumper, m
    lf: float  # CG to front axle, m
    lr: float  # CG to rear axle, m


class PlantLike(Protocol):
    """The plant as the loop uses it: outputs (with the EgoState fields and side_slip) now,
    and a step holding an input record over h."""

    @property
    def outputs(self) -> Any: ...

    def step(self, inputs: Any, h: float) -> Any: ...


class ControllerLike(Protocol):
    def step(self, inp: ControllerInput) -> tuple[ActuatorCommand, Diagnostics]: ...


@dataclass(frozen=True)
class Recording:
    channels: tuple[Channel, ...]
    data: dict[str, np.ndarray]
    plans: tuple[tuple[float, Plan], ...]
    contact: Contact | None
    min_distance: float


@contextmanager
def sparse_gc(young: int = 50_000) -> Iterator[None]:
    """Run the cyclic garbage collector's young-generation pass every `young` allocations (not
    700) while the loop steps: a step makes thousands of short-lived objects that reference
    counting frees, and the default passes cost about a tenth of the loop's time. Results do
    not depend on it; the thresholds are restored after."""
    old = gc.get_threshold()
    gc.set_threshold(young, *old[1:])
    try:
        yield
    finally:
        gc.set_threshold(*old)


def _nan(v: float | None) -> float:
    return math.nan if v is None else float(v)


def to_sensed(d: Detection) -> SensedObject:
    """A sensor detection in the controller's own type (same frame: ego body, front bumper)."""
    return SensedObject(
        id=d.id,
        t_measured=d.t_measured,
        x=d.x,
        y=d.y,
        vx=d.vx,
        vy=d.vy,
        length=d.length,
        width=d.width,
        heading=d.heading,
        cls=ObjectClass(d.cls),
    )


def simulate(
    scenario: Scenario,
    plant: PlantLike,
    make_inputs: Callable[..., Any],
    controller: ControllerLike,
    geometry: EgoGeometry,
    config: LoopConfig | None = None,
) -> Recording:
    """Run the scenario to its end (or first contact); `plant` must already be at its start
    (its `outputs` are the ego state at t = 0).

    `make_inputs(steering_wheel_angle=, brake_decel=, drive_torque=, mu=)` builds the plant's
    input record; the plant's `step(inputs, h)` returns outputs with the EgoState fields.
    """
    return Loop(scenario, plant, make_inputs, controller, geometry, config).run()


@dataclass(frozen=True)
class Fork:
    """The whole bench state at the top of communication step `k` (before the actors' events,
    the driver and the controller at t_k): the plant's serialized FMU state, deep copies of the
    actors, sensor (with its random generator), driver and collision monitor, the held command
    and the samples recorded before t_k. Picklable, so a branch may run in another process on
    another plant instance of the same FMU build."""

    scenario: Scenario
    geometry: EgoGeometry
    config: LoopConfig
    k: int
    plant_state: Any
    world: tuple[Any, ...]  # (actors, sensor, driver, monitor), private copies
    out: Any
    footprint: EgoSample
    cmd: ActuatorCommand
    diag: Diagnostics
    detected: frozenset[int]
    n_objects: int
    rows: tuple[tuple[float, ...], ...]  # the samples before t_k, in `channels` order
    plans: tuple[tuple[float, Plan], ...]

    @property
    def t(self) -> float:
        return self.k * self.config.step

    @property
    def contact(self) -> Contact | None:
        """The first contact before t_k, if any."""
        return self.world[3].contact


class Loop:
    """The co-simulation master as a stepper: `run` steps it to the end; `fork` captures the
    bench state between two steps, and `Loop.resume` continues from a fork with any
    controller (the original's recorded commands, or a fixed command law)."""

    def __init__(
        self,
        scenario: Scenario,
        plant: PlantLike,
        make_inputs: Callable[..., Any],
        controller: ControllerLike,
        geometry: EgoGeometry,
        config: LoopConfig | None = None,
    ) -> None:
        config = config or LoopConfig()
        h = config.step
        ratio = round(config.controller_period / h)
        if ratio < 1 or abs(ratio * h - config.controller_period) > 1e-12:
            raise UserError(
                f"controller period {config.controller_period} s is not a whole multiple "
                f"of the communication step {h} s"
            )
        self.scenario, self.plant, self.geometry, self.config = scenario, plant, geometry, config
        self.controller = controller
        self._make_inputs = make_inputs
        self._ratio = ratio
        self._n_steps = round(scenario.duration / h)
        primary = scenario.primary_actor
        self._i_primary = scenario.actors.index(primary) if primary is not None else None
        self.actors = [Actor(spec) for spec in scenario.actors]
        self.sensor: Sensor | None = Sensor(scenario.sensor)
        self.driver = Driver(scenario.driver)
        self.monitor = CollisionMonitor(
            geometry.length, geometry.width, scenario.actors, config.collision_step
        )
        self.recorder = Recorder(scenario, plant.outputs)
        self.plans: list[tuple[float, Plan]] = []
        self.commands: dict[int, tuple[ActuatorCommand, Diagnostics]] = {}
        self.k = 0
        self.done = False
        self._out = plant.outputs
        self._ego = ego_state(self._out, 0.0, scenario.ego_sensors, 0)
        self._footprint = _footprint_sample(0.0, self._ego, geometry)
        self._cmd = ActuatorCommand(0.0, 0.0, 0.0)
        self._diag = Diagnostics(mode=Mode.NORMAL, reason="not started")
        self._detected: set[int] = set()
        self._n_objects = 0

    @classmethod
    def resume(
        cls,
        fork: Fork,
        plant: Any,
        make_inputs: Callable[..., Any],
        controller: ControllerLike,
        *,
        sense: bool = True,
        driver: Driver | None = None,
    ) -> Loop:
        """A loop that continues `fork` on `plant` (set to the fork's FMU state here) with
        `controller`. `sense=False` leaves the sensor out (for command laws that read no
        objects; the detection channels then record nothing); `driver` replaces the fork's."""
        plant.set_state(fork.plant_state)
        loop = cls(fork.scenario, plant, make_inputs, controller, fork.geometry, fork.config)
        actors, sensor, fork_driver, monitor = copy.deepcopy(fork.world)
        loop.actors, loop.monitor = actors, monitor
        loop.sensor = sensor if sense else None
        loop.driver = driver if driver is not None else fork_driver
        loop.recorder.rows = list(fork.rows)
        loop.plans = list(fork.plans)
        loop.k = fork.k
        loop._out = fork.plant_state.outputs
        loop._ego = ego_state(
            loop._out, fork.k * fork.config.step, loop.scenario.ego_sensors, fork.k
        )
        loop._footprint = fork.footprint
        loop._cmd, loop._diag = fork.cmd, fork.diag
        loop._detected, loop._n_objects = set(fork.detected), fork.n_objects
        return loop

    @property
    def ego(self) -> EgoState:
        """The ego state at t_k as the plant outputs it."""
        return self._ego

    def fork(self) -> Fork:
        """The bench state now, between two steps (see `Fork`)."""
        return Fork(
            scenario=self.scenario,
            geometry=self.geometry,
            config=self.config,
            k=self.k,
            plant_state=self.plant.get_state(),
            world=copy.deepcopy(
                (self.actors, self.sensor, self.driver, self.monitor), self._memo()
            ),
            out=self._out,
            footprint=self._footprint,
            cmd=self._cmd,
            diag=self._diag,
            detected=frozenset(self._detected),
            n_objects=self._n_objects,
            rows=tuple(self.recorder.rows),
            plans=tuple(self.plans),
        )

    def _memo(self) -> dict[int, Any]:
        """The immutable values a fork shares with the loop instead of copying them: the specs
        and the actors' states (frozen; an actor's next state is a new object)."""
        shared: list[Any] = [*self.scenario.actors, self.scenario.sensor, self.scenario.driver]
        shared += [self.monitor.actors, self.driver.spec]
        shared += [a.spec for a in self.actors]
        shared += [a.state for a in self.actors]
        return {id(x): x for x in shared}

    def run(self, until_k: int | None = None) -> Recording:
        """Step to the end of the scenario (or first contact), or until step `until_k`."""
        with sparse_gc():
            while not self.done and (until_k is None or self.k < until_k):
                self.step()
        return self.recording()

    def recording(self) -> Recording:
        return Recording(
            self.recorder.channels,
            self.recorder.columns(),
            tuple(self.plans),
            self.monitor.contact,
            self.monitor.min_distance,
        )

    def step(self) -> None:
        """Record the sample at t_k and, unless the run is over, advance the bench to t_k+1."""
        config, geometry, road = self.config, self.geometry, self.scenario.road
        h, k, ego, out = config.step, self.k, self._ego, self._out
        t = k * h
        c, s = math.cos(ego.yaw), math.sin(ego.yaw)
        x_front = ego.x + geometry.cg_to_front * c
        pose = EgoPose(x_front, ego.y + geometry.cg_to_front * s, ego.yaw)
        gaps = [a.near_face_x() - x_front for a in self.actors]
        speed = math.hypot(ego.vx, ego.vy)
        view = EgoView(pose.x, pose.y, ego.yaw, speed, ego.ax, geometry.length, geometry.width)
        for a, gap in zip(self.actors, gaps, strict=True):
            a.update(t, gap, view)
        action = self.driver.step(
            t, gaps[self._i_primary] if self._i_primary is not None else math.inf
        )
        done = k >= self._n_steps or (config.stop_on_collision and self.monitor.contact is not None)
        done = done or any(a.stopped for a in self.actors)  # a scenario stop condition
        if not done and k % self._ratio == 0:
            detections = (
                self.sensor.measure(t, pose, self.actors) if self.sensor is not None else []
            )
            self._detected = {d.id for d in detections}
            self._n_objects = len(detections)
            inp = ControllerInput(
                ego=ego,
                objects=tuple(to_sensed(d) for d in detections),
                road=RoadInfo(
                    road.lane_width,
                    road.lanes_left,
                    road.lanes_right,
                    friction_estimate(road, x_front),
                ),
                driver=DriverInput(action.steer_torque, action.brake_pedal, action.accel_pedal),
            )
            self._cmd, self._diag = self.controller.step(inp)
            self.commands[k] = (self._cmd, self._diag)
            plan = self._diag.plan
            if plan is not None and (not self.plans or self.plans[-1][1] is not plan):
                self.plans.append((t, plan))
        cmd, diag = self._cmd, self._diag
        brake = max(cmd.brake_decel, self.driver.brake_decel(action))
        torque = cmd.drive_torque + self.driver.drive_torque(action)
        mu_f = road.mu_at(ego.x + geometry.lf * c)
        mu_r = road.mu_at(ego.x - geometry.lr * c)
        self.recorder.record(
            (  # EGO_CHANNELS, in order
                t,
                ego.x,
                ego.y,
                ego.yaw,
                ego.vx,
                ego.vy,
                ego.yaw_rate,
                ego.ax,
                ego.ay,
                ego.road_wheel_angle,
                ego.steering_wheel_angle,
                out.side_slip,
                x_front,
                mu_f,  # mu
                cmd.steering_wheel_angle,  # cmd_steering_wheel_angle
                cmd.brake_decel,  # cmd_brake_decel
                cmd.drive_torque,  # cmd_drive_torque
                brake,  # brake_decel
                torque,  # drive_torque
                action.steer_torque,  # driver_steer_torque
                action.brake_pedal,  # driver_brake_pedal
                float(MODE_CODES[diag.mode]),  # mode
                diag.a_target,
                _nan(diag.target_id),
                _nan(diag.gap),
                _nan(diag.L_w),
                _nan(diag.L_b),
                _nan(diag.L_s),
                _nan(diag.ttc_inv),
                diag.lateral_error,
                diag.heading_error,
                float(self._n_objects),  # n_objects
            ),
            out,
            self.actors,
            gaps,
            self._detected,
        )
        if done:
            self.done = True
            return
        e0 = self._footprint
        out = self._out = self.plant.step(
            self._make_inputs(
                steering_wheel_angle=cmd.steering_wheel_angle,
                brake_decel=brake,
                drive_torque=torque,
                mu=(mu_f, mu_f, mu_r, mu_r),
            ),
            h,
        )
        self.k = k = k + 1
        ego = self._ego = ego_state(out, k * h, self.scenario.ego_sensors, k)
        before = [a.state for a in self.actors]
        for a in self.actors:
            a.advance(h)
        self._footprint = _footprint_sample(k * h, ego, geometry)
        self.monitor.check(e0, self._footprint, before)


class Recorder:
    """The samples of one run, recorded by channel name: the ego's channels (`EGO_CHANNELS`),
    the plant's further outputs and eight channels per actor, in that order."""

    def __init__(self, scenario: Scenario, outputs: Any) -> None:
        extra = plant_channels(outputs)
        self.channels = (
            EGO_CHANNELS
            + tuple(c for _, _, c in extra)
            + tuple(c for a in scenario.actors for c in actor_channels(a.name))
        )
        self._ego_names = tuple(c.name for c in EGO_CHANNELS)
        # each plant output once; a per-wheel one fills its four channels in wheel order
        self._extra = list(dict.fromkeys((attr, wheel is not None) for attr, wheel, _ in extra))
        self.rows: list[tuple[float, ...]] = []

    def record(
        self,
        ego: tuple[float, ...],
        out: Any,
        actors: list[Actor],
        gaps: list[float],
        detected: set[int],
    ) -> None:
        """One sample: `ego` holds the EGO_CHANNELS values in their order (a tuple, not a dict
        by name: this runs every step)."""
        if len(ego) != len(self._ego_names):
            raise ValueError(
                f"ego sample has {len(ego)} values, EGO_CHANNELS {len(self._ego_names)}"
            )
        row = list(ego)
        for attr, per_wheel in self._extra:
            v = getattr(out, attr)
            if per_wheel:
                row += (v[0], v[1], v[2], v[3])
            else:
                row.append(v)
        for i, (a, gap) in enumerate(zip(actors, gaps, strict=True)):
            st = a.state
            row += (st.x, st.y, st.heading, st.speed, st.vy, gap, a.revealed, i + 1 in detected)
        self.rows.append(tuple(row))

    def columns(self) -> dict[str, np.ndarray]:
        n = len(self.channels)
        columns = np.asarray(self.rows, dtype=np.float64).reshape(len(self.rows), n).T
        return {c.name: columns[j].copy() for j, c in enumerate(self.channels)}


def _footprint_sample(t: float, ego: EgoState, g: EgoGeometry) -> EgoSample:
    """The ego's footprint centre and velocity over ground, for the collision monitor."""
    c, s = math.cos(ego.yaw), math.sin(ego.yaw)
    off = g.cg_to_front - 0.5 * g.length
    return EgoSample(
        t=t,
        x=ego.x + off * c,
        y=ego.y + off * s,
        yaw=ego.yaw,
        vx=c * ego.vx - s * ego.vy,
        vy=s * ego.vx + c * ego.vy,
    )
