"""Other road users: event-driven point kinematics with a rectangular footprint.

An actor moves along its `heading` at `speed`, plus a `lateral_speed` in the road frame's y
(a drift or a lane change without turning the footprint). Events change that motion when their
trigger fires: at a time, or when the gap from the ego front bumper to the actor's nearest face
falls to a value. An event may set an acceleration along the heading (negative: until standstill
unless `speed` is given; with `speed`: at |accel| until that speed), a new speed at once, a new
heading, or a new lateral speed. Triggers are evaluated at the loop's communication points, so an
event starts at most one communication step after the exact crossing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

ACTOR_TYPES = ("car", "truck", "pedestrian", "cyclist", "object")


@dataclass(frozen=True)
class Trigger:
    """Fires at `time` (s) or once the gap is at most `gap` (m); exactly one is set."""

    time: float | None = None
    gap: float | None = None

    def fired(self, t: float, gap: float) -> bool:
        if self.time is not None:
            return t >= self.time - 1e-9
        return self.gap is not None and gap <= self.gap


@dataclass(frozen=True)
class ActorEvent:
    when: Trigger
    accel: float | None = None  # m/s^2 along the heading
    speed: float | None = None  # m/s, target (with accel) or set at once
    heading: float | None = None  # rad, set at once
    lateral_speed: float | None = None  # m/s along road y, set at once


@dataclass(frozen=True)
class ActorSpec:
    """An actor as the scenario file gives it; `x, y` is the footprint centre at t = 0."""

    name: str
    type: str
    length: float
    width: float
    x: float
    y: float
    heading: float = 0.0
    speed: float = 0.0
    lateral_speed: float = 0.0
    visible: Trigger | None = None  # hidden from the sensor until this fires (occlusion)
    events: tuple[ActorEvent, ...] = ()


@dataclass(frozen=True)
class ActorState:
    t: float
    x: float
    y: float
    heading: float
    speed: float
    lateral_speed: float
    accel: float = 0.0
    target_speed: float | None = None  # where the acceleration ends; None: it does not

    @property
    def vx(self) -> float:
        """Road-frame velocity, x."""
        return self.speed * math.cos(self.heading)

    @property
    def vy(self) -> float:
        """Road-frame velocity, y."""
        return self.speed * math.sin(self.heading) + self.lateral_speed


def propagate(state: ActorState, h: float) -> ActorState:
    """The state after `h` seconds of the current motion (exact for piecewise-constant accel)."""
    a, v = state.accel, state.speed
    t_acc = h
    if a != 0.0 and state.target_speed is not None:
        t_acc = min(h, max(0.0, (state.target_speed - v) / a))
    s = v * t_acc + 0.5 * a * t_acc * t_acc
    v_end = v + a * t_acc
    reached = a != 0.0 and state.target_speed is not None and t_acc < h
    if reached:
        v_end = state.target_speed
        s += v_end * (h - t_acc)
    return replace(
        state,
        t=state.t + h,
        x=state.x + s * math.cos(state.heading),
        y=state.y + s * math.sin(state.heading) + state.lateral_speed * h,
        speed=v_end,
        accel=0.0 if reached else a,
        target_speed=None if reached else state.target_speed,
    )


def apply_event(state: ActorState, event: ActorEvent) -> ActorState:
    """The motion after `event` takes effect."""
    accel, target, speed = state.accel, state.target_speed, state.speed
    if event.accel is not None and event.speed is not None:
        diff = event.speed - speed
        accel = math.copysign(abs(event.accel), diff) if diff != 0.0 else 0.0
        target = event.speed if diff != 0.0 else None
    elif event.accel is not None:
        accel = event.accel
        target = 0.0 if accel < 0.0 else None
    elif event.speed is not None:
        speed, accel, target = event.speed, 0.0, None
    heading = state.heading if event.heading is None else event.heading
    lateral = state.lateral_speed if event.lateral_speed is None else event.lateral_speed
    return replace(
        state, speed=speed, accel=accel, target_speed=target, heading=heading, lateral_speed=lateral
    )


def half_extent_x(length: float, width: float, heading: float) -> float:
    """Half of a rectangle's extent along the road's x."""
    return 0.5 * length * abs(math.cos(heading)) + 0.5 * width * abs(math.sin(heading))


class Actor:
    """One road user during a run: its state, its pending events and whether it is revealed."""

    def __init__(self, spec: ActorSpec) -> None:
        self.spec = spec
        self.state = ActorState(
            t=0.0,
            x=spec.x,
            y=spec.y,
            heading=spec.heading,
            speed=spec.speed,
            lateral_speed=spec.lateral_speed,
        )
        self._pending = list(range(len(spec.events)))
        self.revealed = spec.visible is None
        self.fired: list[tuple[float, int]] = []  # (time, event index)

    @property
    def has_pending_events(self) -> bool:
        return bool(self._pending)

    def near_face_x(self) -> float:
        """x of the footprint's face nearest to an ego coming from -x."""
        s = self.state
        return s.x - half_extent_x(self.spec.length, self.spec.width, s.heading)

    def update(self, t: float, gap: float) -> None:
        """Fire the events (in file order) and the reveal whose triggers hold at `t` and `gap`."""
        for i in list(self._pending):
            event = self.spec.events[i]
            if event.when.fired(t, gap):
                self.state = apply_event(self.state, event)
                self._pending.remove(i)
                self.fired.append((t, i))
        if not self.revealed and self.spec.visible is not None:
            self.revealed = self.spec.visible.fired(t, gap)

    def advance(self, h: float) -> None:
        self.state = propagate(self.state, h)
