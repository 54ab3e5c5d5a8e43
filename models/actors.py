"""Other road users: event-driven point kinematics with a rectangular footprint.

An actor moves along its `heading` at `speed`, plus a `lateral_speed` in the road frame's y
(a drift or a lane change without turning the footprint). Events change that motion when their
trigger fires: at a time, or when the gap from the ego front bumper to the actor's nearest face
falls to a value. An event may set an acceleration along the heading (negative: until standstill
unless `speed` is given; with `speed`: at |accel| until that speed), a new speed at once, a new
heading, or a new lateral speed. Triggers are evaluated at the loop's communication points, so an
event starts at most one communication step after the exact crossing.

The motion program grows, for scenarios imported from OpenSCENARIO, by three shaped transitions
(one mechanism: a profile that runs from the state at the event to a target): a speed profile
(linear, cubic or sinusoidal over a duration, a distance or an average rate), a lateral profile
(the footprint centre's y to a target, shaped, over a duration, a travelled distance or within a
peak lateral acceleration; the footprint does not yaw) and a synchronisation that times the actor
to reach a point when the ego reaches its own. Triggers may then also read the ego (time
headway, time to collision, distance to a point), be strict, delayed or edge-triggered.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, replace
from typing import Any

from common.geometry import half_extents

ACTOR_TYPES = ("car", "truck", "pedestrian", "cyclist", "object")
SHAPES = ("linear", "cubic", "sinusoidal")
TRIGGER_KINDS = (
    "time",
    "gap",
    "headway",
    "ttc",
    "distance",
    "ego_speed",
    "relative_speed",
    "own_speed",
    "after",
    "standstill",
    "travelled",
    "own_accel",
    "variable",
    "ego_standstill",
    "ego_travelled",
    "ego_accel",
    "collision",
)
# the ego is at rest below this speed: the plant's tyres bring it to rest only asymptotically
EGO_REST_SPEED = 1e-3  # m/s
RULES = ("lessThan", "lessOrEqual", "equalTo", "notEqualTo", "greaterOrEqual", "greaterThan")


@dataclass(frozen=True)
class EgoView:
    """What an actor's triggers may read of the ego at a communication point."""

    x_front: float  # road x of the middle of the front bumper
    y_front: float
    yaw: float
    speed: float  # over ground, m/s
    accel: float = 0.0  # longitudinal (body x) acceleration, m/s^2
    length: float = 0.0  # footprint, m (for the collision trigger)
    width: float = 0.0

    def point(self, behind_front: float) -> tuple[float, float]:
        """A point on the ego's centre line `behind_front` metres behind its front bumper."""
        return (
            self.x_front - behind_front * math.cos(self.yaw),
            self.y_front - behind_front * math.sin(self.yaw),
        )


@dataclass(frozen=True)
class Trigger:
    """Fires at `time` (s), once the gap is at most `gap` (m), or (these read the ego) once the
    ego's time headway to the actor (gap / ego speed) is at most `headway` (s), its time to
    collision (gap / closing speed) at most `ttc` (s), or the distance from the ego point
    `ego_offset` m behind its front bumper to `point` (or to the actor's centre) at most
    `distance` (m, `along` euclidean or longitudinal), or once the ego's speed (`ego_speed`),
    the ego's speed less the actor's (`relative_speed`) or the actor's own (`own_speed`) is at
    most the value (m/s). Exactly one kind is set. `above` turns "at most" into "at least";
    `strict` makes the comparison strict (> time, < value); `delay` holds the firing that long
    after the condition first holds; `rising` needs the condition to have been false at an
    earlier evaluation, `falling` to have been true (both: either edge), and the edge latches.
    The actor's own kinds: it has stood still (speed 0) for `standstill` s, it has travelled at
    least `travelled` m along its heading since t = 0, its acceleration along the heading is at
    most (`above`: at least) `own_accel`. `after` with `actor` reads an event of that (watched)
    actor. `variable` compares a storyboard variable (`var_initial` at t = 0, changed by the
    variable events of this actor and its watched ones) with `var_value` by `var_rule`.
    The ego's: it has been at rest (under `EGO_REST_SPEED`) for `ego_standstill` s, its point
    `ego_offset` m behind its front has travelled at least `ego_travelled` m since t = 0 (the
    chords between communication points), its longitudinal acceleration is at most (`above`:
    at least) `ego_accel`. `collision`: the footprints of the ego (or, with `actor`, of that
    watched actor) and this actor overlap at a communication point. `centres` measures a
    headway or time to collision from the ego point `ego_offset` m behind its front to the
    actor's centre (along x) instead of the gap.
    """

    time: float | None = None
    gap: float | None = None
    headway: float | None = None
    ttc: float | None = None
    distance: float | None = None
    ego_speed: float | None = None
    relative_speed: float | None = None
    own_speed: float | None = None
    after: int | None = None  # another event of this actor: once it has ended (or `started`)
    started: bool = False
    actor: str | None = None  # with `after`: the event is this watched actor's
    standstill: float | None = None
    travelled: float | None = None
    own_accel: float | None = None
    variable: str | None = None
    ego_standstill: float | None = None
    ego_travelled: float | None = None
    ego_accel: float | None = None
    collision: bool = False
    centres: bool = False  # headway, ttc: from the ego point `ego_offset` to the actor's centre
    var_rule: str = "equalTo"
    var_value: float = 0.0
    var_initial: float = 0.0
    above: bool = False
    point: tuple[float, float] | None = None
    ego_offset: float = 0.0
    along: str = "euclidean"
    strict: bool = False
    delay: float = 0.0
    rising: bool = False
    falling: bool = False
    # a composite trigger (no kind of its own): fires once all of any one group hold
    any_of: tuple[tuple[Trigger, ...], ...] = ()

    @property
    def reads_ego(self) -> bool:
        kinds = (self.headway, self.ttc, self.distance, self.ego_speed, self.relative_speed)
        ego = (self.ego_standstill, self.ego_travelled, self.ego_accel)
        return any(k is not None for k in (*kinds, *ego)) or self.collision

    @property
    def plain(self) -> bool:
        """A time or gap trigger with no option: the bench's original kinds."""
        options = self.strict or self.delay or self.rising or self.falling or self.any_of
        own = any(
            getattr(self, k) is not None
            for k in ("own_speed", "after", "standstill", "travelled", "own_accel", "variable")
        )
        options = options or self.above
        return not (self.reads_ego or options or own)

    def leaves(self) -> tuple[Trigger, ...]:
        """The simple triggers this one is made of (itself, when it is simple)."""
        return tuple(leaf for g in self.any_of for t in g for leaf in t.leaves()) or (self,)

    def fired(self, t: float, gap: float) -> bool:
        if self.time is not None:
            return t > self.time + 1e-9 if self.strict else t >= self.time - 1e-9
        return self.gap is not None and self._below(gap, self.gap)

    def _below(self, value: float, limit: float) -> bool:
        """At most (or, with `above`, at least) the limit; strictly with `strict`."""
        if self.above:
            return value > limit if self.strict else value >= limit
        return value < limit if self.strict else value <= limit

    def holds(self, t: float, gap: float, ego: EgoView | None, state: ActorState) -> bool:
        """The condition itself (before `delay` and `rising`) at this communication point."""
        if self.own_speed is not None:
            return self._below(state.speed, self.own_speed)
        if self.travelled is not None:
            return self._below(state.travelled, self.travelled)
        if self.own_accel is not None:
            return self._below(state.accel, self.own_accel)
        if not self.reads_ego:
            return self.fired(t, gap)
        if ego is None:
            raise ValueError("this trigger reads the ego: give the ego's state")
        if self.centres:  # between reference points rather than the gap
            gap = state.x - ego.point(self.ego_offset)[0]
        if self.headway is not None:
            return ego.speed > 0.0 and self._below(gap / ego.speed, self.headway)
        if self.ego_speed is not None:
            return self._below(ego.speed, self.ego_speed)
        if self.ego_accel is not None:
            return self._below(ego.accel, self.ego_accel)
        if self.relative_speed is not None:
            return self._below(ego.speed - state.speed, self.relative_speed)
        if self.ttc is not None:
            closing = ego.speed * math.cos(ego.yaw) - state.vx
            return closing > 0.0 and gap >= 0.0 and self._below(gap / closing, self.ttc)
        px, py = self.point if self.point is not None else (state.x, state.y)
        ex, ey = ego.point(self.ego_offset)
        d = abs(px - ex) if self.along == "longitudinal" else math.hypot(px - ex, py - ey)
        return self._below(d, self.distance)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Sync:
    """Time the actor to reach `point` (its centre, road x, y) when the ego point `ego_offset` m
    behind its front bumper reaches road x `ego_x`. Without `final_speed` the actor's speed is
    set at every communication point so that both arrive together at their current speeds; with
    it, the actor keeps its motion until moving on at `final_speed` brings it there when the ego
    arrives, then moves on at that speed (a timed start, as VRU targets are run)."""

    ego_x: float
    point: tuple[float, float]
    ego_offset: float = 0.0
    final_speed: float | None = None


@dataclass(frozen=True)
class Polyline:
    """A polyline of footprint-centre points (road x, y). Without `times` the actor moves along
    it at its own speed from the path's point nearest to it; with `times` (s after the event,
    from 0, increasing) it is at each vertex at its time, from the first vertex. The footprint
    turns with the segments; past the last vertex it goes on straight."""

    points: tuple[tuple[float, float], ...]
    times: tuple[float, ...] | None = None

    def lengths(self) -> tuple[float, ...]:
        """Cumulative arc length at each vertex."""
        out = [0.0]
        for (x0, y0), (x1, y1) in zip(self.points, self.points[1:], strict=False):
            out.append(out[-1] + math.hypot(x1 - x0, y1 - y0))
        return tuple(out)

    def at(self, s: float) -> tuple[float, float, float]:
        """Point and heading at arc length s (clamped to the path)."""
        cum = self.lengths()
        k = 0
        while k < len(cum) - 2 and s > cum[k + 1]:
            k += 1
        (x0, y0), (x1, y1) = self.points[k], self.points[k + 1]
        seg = cum[k + 1] - cum[k]
        u = 0.0 if seg == 0.0 else min(1.0, max(0.0, (s - cum[k]) / seg))
        return x0 + u * (x1 - x0), y0 + u * (y1 - y0), math.atan2(y1 - y0, x1 - x0)

    def nearest(self, x: float, y: float) -> float:
        """Arc length of the path's point nearest to (x, y)."""
        cum, best, best_s = self.lengths(), math.inf, 0.0
        for k, ((x0, y0), (x1, y1)) in enumerate(zip(self.points, self.points[1:], strict=False)):
            dx, dy = x1 - x0, y1 - y0
            seg2 = dx * dx + dy * dy
            u = 0.0 if seg2 == 0.0 else min(1.0, max(0.0, ((x - x0) * dx + (y - y0) * dy) / seg2))
            d = math.hypot(x0 + u * dx - x, y0 + u * dy - y)
            if d < best:
                best, best_s = d, cum[k] + u * math.sqrt(seg2)
        return best_s


@dataclass(frozen=True)
class Keep:
    """Hold the actor (heading along +x) `distance` m, or `time_gap` s at the ego's speed, ahead
    of the ego: from its front bumper to the actor's near face (`freespace`), or from the ego
    point `ego_offset` m behind its front to the actor's centre; at the ego's speed. `behind`:
    the same distance behind the ego (from its rear bumper to the actor's front, or from that
    ego point to the actor's centre). While `continuous` it is held at every communication
    point; otherwise it is placed once. With `max_accel` and `max_decel` (m/s^2, and at most
    `max_speed`) it is not placed but driven there in minimum time within them: at each
    communication point it accelerates (or decelerates) at the limit towards the speed that,
    held for the step to come, would still let it stop on the target point (moving at the ego's
    speed) at the other limit: v_ego + sign(e) (sqrt((a h)^2 + 2 a |e|) - a h) for a distance e
    still to go and the communication step h."""

    distance: float | None = None
    time_gap: float | None = None
    freespace: bool = True
    ego_offset: float = 0.0
    continuous: bool = True
    behind: bool = False
    max_accel: float | None = None
    max_decel: float | None = None
    max_speed: float | None = None


@dataclass(frozen=True)
class Following:
    """A path being followed: arc length done (untimed) or its start time (timed)."""

    path: Polyline
    s: float = 0.0
    t0: float = 0.0


@dataclass(frozen=True)
class ActorEvent:
    when: Trigger
    accel: float | None = None  # m/s^2 along the heading
    speed: float | None = None  # m/s, target (with accel) or set at once
    heading: float | None = None  # rad, set at once
    lateral_speed: float | None = None  # m/s along road y, set at once
    # with `speed`: reach it along `shape` over one of duration (s), distance (m), rate (m/s^2)
    shape: str | None = None
    duration: float | None = None
    distance: float | None = None
    rate: float | None = None
    # the footprint centre's road y moves to `y` along `lateral_shape` over one of these
    y: float | None = None
    lateral_shape: str = "linear"
    lateral_duration: float | None = None
    lateral_distance: float | None = None
    lateral_accel: float | None = None  # peak lateral acceleration, m/s^2
    sync: Sync | None = None
    path: Polyline | None = None  # follow a polyline (its heading) from here
    keep: Keep | None = None  # hold a distance ahead of the ego
    # a storyboard variable: set to `set_to`, or `add` to it, or `multiply` it (no motion)
    variable: str | None = None
    set_to: float | None = None
    add: float | None = None
    multiply: float | None = None
    relative_to: str | None = None  # "ego" or "self": `speed` is a change (or a factor) of its
    factor: bool = False  # speed, taken when the event fires
    continuous: bool = False  # with relative_to "ego": kept so at every communication point
    # (with `accel`: approached at that rate, the target taken anew at each one)
    stop: bool = False  # the run ends at the communication point where this fires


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
    # actors whose events (or variable changes) this one's triggers read: run alongside it
    watched: tuple[ActorSpec, ...] = ()


def var_rule_holds(rule: str, have: float, want: float) -> bool:
    """OpenSCENARIO's rules, `have` compared with `want`."""
    return {
        "lessThan": have < want,
        "lessOrEqual": have <= want,
        "equalTo": have == want,
        "notEqualTo": have != want,
        "greaterOrEqual": have >= want,
        "greaterThan": have > want,
    }[rule]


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
    speed_profile: Profile | None = None  # a shaped speed transition under way
    lateral_profile: Profile | None = None  # a shaped lateral transition under way
    travelled: float = 0.0  # m along the path since t = 0 (for distance-based profiles)
    following: Following | None = None  # a path being followed

    @property
    def vx(self) -> float:
        """Road-frame velocity, x."""
        return self.speed * math.cos(self.heading)

    @property
    def vy(self) -> float:
        """Road-frame velocity, y."""
        return self.speed * math.sin(self.heading) + self.lateral_speed


@dataclass(frozen=True)
class Profile:
    """A shaped transition from `start` to `end` over `span`, measured in time from `t0` or in
    travelled distance from `s0`."""

    start: float
    end: float
    shape: str
    span: float
    t0: float | None = None
    s0: float | None = None

    def progress(self, t: float, travelled: float) -> float:
        done = (t - self.t0) if self.t0 is not None else (travelled - self.s0)  # type: ignore
        return min(1.0, max(0.0, done / self.span)) if self.span > 0.0 else 1.0

    def value(self, p: float) -> float:
        return self.start + (self.end - self.start) * shape_value(self.shape, p)


def shape_value(shape: str, p: float) -> float:
    """The transition shapes of OpenSCENARIO, 0 at p = 0 and 1 at p = 1."""
    if shape == "linear":
        return p
    if shape == "cubic":
        return p * p * (3.0 - 2.0 * p)
    return 0.5 * (1.0 - math.cos(math.pi * p))


def shape_slope(shape: str, p: float) -> float:
    """d(shape_value)/dp."""
    if shape == "linear":
        return 1.0
    if shape == "cubic":
        return 6.0 * p * (1.0 - p)
    return 0.5 * math.pi * math.sin(math.pi * p)


def shape_integral(shape: str, p: float) -> float:
    """The integral of shape_value from 0 to p."""
    if shape == "linear":
        return 0.5 * p * p
    if shape == "cubic":
        return p**3 - 0.5 * p**4
    return 0.5 * p - math.sin(math.pi * p) / (2.0 * math.pi)


def propagate(state: ActorState, h: float) -> ActorState:
    """The state after `h` seconds of the current motion (exact for piecewise-constant accel and
    for the shaped profiles)."""
    if state.following is not None:
        return _propagate_path(state, h)
    if state.speed_profile is not None or state.lateral_profile is not None:
        return _propagate_profiles(state, h)
    s, v_end, reached = _constant_accel(state, h)
    # built field by field, not with `replace` (a third of its time): the collision check
    # propagates every actor at each of its 1 ms samples near the ego
    return ActorState(
        state.t + h,
        state.x + s * math.cos(state.heading),
        state.y + s * math.sin(state.heading) + state.lateral_speed * h,
        state.heading,
        v_end,
        state.lateral_speed,
        0.0 if reached else state.accel,
        None if reached else state.target_speed,
        None,
        None,
        state.travelled + s,
        None,
    )


def _constant_accel(state: ActorState, h: float) -> tuple[float, float, bool]:
    """Distance, end speed and whether the target speed is reached, over `h` at `accel`."""
    a, v = state.accel, state.speed
    t_acc = h
    if a != 0.0 and state.target_speed is not None:
        t_acc = min(h, max(0.0, (state.target_speed - v) / a))
    s = v * t_acc + 0.5 * a * t_acc * t_acc
    v_end = v + a * t_acc
    reached = a != 0.0 and state.target_speed is not None and t_acc < h
    if reached:
        v_end = state.target_speed  # type: ignore[assignment]
        s += v_end * (h - t_acc)
    return s, v_end, reached


def _speed_step(state: ActorState, h: float) -> tuple[float, ActorState]:
    """Distance along the heading over `h`, and the state's speed fields after it."""
    prof = state.speed_profile
    if prof is None:
        s, v_end, reached = _constant_accel(state, h)
        return s, replace(
            state,
            speed=v_end,
            accel=0.0 if reached else state.accel,
            target_speed=None if reached else state.target_speed,
        )
    T, dv = prof.span, prof.end - prof.start
    p0, p1 = prof.progress(state.t, 0.0), prof.progress(state.t + h, 0.0)
    s = prof.start * h + dv * T * (shape_integral(prof.shape, p1) - shape_integral(prof.shape, p0))
    if p1 >= 1.0:
        s += dv * (state.t + h - (prof.t0 + T))  # type: ignore[operator]  # at the end speed
        return s, replace(state, speed=prof.end, accel=0.0, speed_profile=None)
    accel = dv * shape_slope(prof.shape, p1) / T
    return s, replace(state, speed=prof.value(p1), accel=accel)


def _propagate_profiles(state: ActorState, h: float) -> ActorState:
    s, moved = _speed_step(state, h)
    v_end = moved.speed
    travelled = state.travelled + s
    x = state.x + s * math.cos(state.heading)
    y_along = s * math.sin(state.heading)
    lat = state.lateral_profile
    if lat is None:
        y = state.y + y_along + state.lateral_speed * h
        return replace(moved, t=state.t + h, x=x, y=y, travelled=travelled)
    p = lat.progress(state.t + h, travelled)
    if p >= 1.0:
        y, lateral_speed, lat_next = lat.end, 0.0, None
    else:
        rate = 1.0 / lat.span if lat.t0 is not None else v_end / lat.span
        y, lateral_speed, lat_next = (
            lat.value(p),
            (lat.end - lat.start) * shape_slope(lat.shape, p) * rate,
            lat,
        )
    return replace(
        moved,
        t=state.t + h,
        x=x,
        y=y + y_along,
        lateral_speed=lateral_speed,
        lateral_profile=lat_next,
        travelled=travelled,
    )


def _propagate_path(state: ActorState, h: float) -> ActorState:
    f = state.following
    path = f.path  # type: ignore[union-attr]
    if path.times is None:
        ds, moved = _speed_step(state, h)
        s, total = f.s + ds, path.lengths()[-1]  # type: ignore[union-attr]
        if s <= total:
            x, y, heading = path.at(s)
            follow: Following | None = replace(f, s=s)  # type: ignore[arg-type]
        else:
            x, y, heading = path.at(total)
            x, y = x + (s - total) * math.cos(heading), y + (s - total) * math.sin(heading)
            follow = None
        return replace(
            moved,
            t=state.t + h,
            x=x,
            y=y,
            heading=heading,
            following=follow,
            travelled=state.travelled + ds,
        )
    tau, times = state.t + h - f.t0, path.times  # type: ignore[union-attr]
    k = 0
    while k < len(times) - 2 and tau > times[k + 1]:
        k += 1
    (x0, y0), (x1, y1) = path.points[k], path.points[k + 1]
    dt = times[k + 1] - times[k]
    speed = math.hypot(x1 - x0, y1 - y0) / dt
    heading = math.atan2(y1 - y0, x1 - x0)
    u = (tau - times[k]) / dt
    x, y = x0 + u * (x1 - x0), y0 + u * (y1 - y0)  # past the end: on, straight (u > 1)
    return replace(
        state,
        t=state.t + h,
        x=x,
        y=y,
        heading=heading,
        speed=speed,
        accel=0.0,
        target_speed=None,
        speed_profile=None,
        following=None if tau >= times[-1] else f,
        travelled=state.travelled + math.hypot(x - state.x, y - state.y),
    )


def profile_span(shape: str, v0: float, v1: float, event: ActorEvent) -> float:
    """The duration of a speed transition from v0 to v1 given by duration, distance or rate."""
    if event.duration is not None:
        return event.duration
    if event.distance is not None:
        mean = 0.5 * (v0 + v1)  # every shape is symmetric: the mean speed is the midpoint
        return event.distance / mean if mean > 0.0 else 0.0
    return abs(v1 - v0) / event.rate if event.rate else 0.0  # average rate


def lateral_span(event: ActorEvent, delta: float) -> tuple[float, bool]:
    """The lateral transition's span and whether it is a travelled distance (else a time)."""
    if event.lateral_distance is not None:
        return event.lateral_distance, True
    if event.lateral_duration is not None:
        return event.lateral_duration, False
    a, d = event.lateral_accel or 0.0, abs(delta)
    if event.lateral_shape == "cubic":  # peak |y''| = 6 d / T^2
        return math.sqrt(6.0 * d / a), False
    return math.pi * math.sqrt(d / (2.0 * a)), False  # sinusoidal: peak = pi^2 d / (2 T^2)


def apply_event(state: ActorState, event: ActorEvent) -> ActorState:
    """The motion after `event` takes effect."""
    state = _apply_basic(state, event)
    if event.shape is not None and event.speed is not None:
        span = profile_span(event.shape, state.speed, event.speed, event)
        prof = Profile(state.speed, event.speed, event.shape, span, t0=state.t)
        state = replace(state, accel=0.0, target_speed=None, speed_profile=prof)
    if event.path is not None:
        path = event.path
        if path.times is None:
            s = path.nearest(state.x, state.y)
            x, y, heading = path.at(s)
            follow = Following(path, s=s)
        else:
            (x, y), (x1, y1) = path.points[0], path.points[1]
            heading = math.atan2(y1 - y, x1 - x)
            follow = Following(path, t0=state.t)
            dt = path.times[1] - path.times[0]
            state = replace(
                state,
                speed=math.hypot(x1 - x, y1 - y) / dt,
                accel=0.0,
                target_speed=None,
                speed_profile=None,
            )
        state = replace(
            state,
            x=x,
            y=y,
            heading=heading,
            following=follow,
            lateral_speed=0.0,
            lateral_profile=None,
        )
    if event.y is not None:
        span, by_distance = lateral_span(event, event.y - state.y)
        start = {"s0": state.travelled} if by_distance else {"t0": state.t}
        prof = Profile(state.y, event.y, event.lateral_shape, span, **start)
        state = replace(state, lateral_speed=0.0, lateral_profile=prof)
    return state


def _apply_basic(state: ActorState, event: ActorEvent) -> ActorState:
    accel, target, speed = state.accel, state.target_speed, state.speed
    profile = state.speed_profile
    if event.shape is not None:
        pass  # a shaped speed change: apply_event starts its profile
    elif event.accel is not None and event.speed is not None:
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
    touched = event.accel is not None or event.speed is not None
    turned = event.heading is not None or event.lateral_speed is not None or event.y is not None
    return replace(
        state,
        speed=speed,
        accel=accel,
        target_speed=target,
        heading=heading,
        lateral_speed=lateral,
        speed_profile=None if touched else profile,
        lateral_profile=None if event.lateral_speed is not None else state.lateral_profile,
        following=None if turned else state.following,
    )


def rectangles_overlap(
    a: tuple[float, float, float, float, float], b: tuple[float, float, float, float, float]
) -> bool:
    """Whether two rectangles (centre x, y, heading, length, width) overlap or touch
    (separating-axis test on the four edge directions)."""

    def corners(r: tuple[float, float, float, float, float]) -> list[tuple[float, float]]:
        x, y, h, length, width = r
        c, s = math.cos(h), math.sin(h)
        return [
            (
                x + u * 0.5 * length * c - v * 0.5 * width * s,
                y + u * 0.5 * length * s + v * 0.5 * width * c,
            )
            for u, v in ((1, 1), (1, -1), (-1, -1), (-1, 1))
        ]

    pa, pb = corners(a), corners(b)
    for h in (a[2], a[2] + 0.5 * math.pi, b[2], b[2] + 0.5 * math.pi):
        ax, ay = math.cos(h), math.sin(h)
        da = [x * ax + y * ay for x, y in pa]
        db = [x * ax + y * ay for x, y in pb]
        if max(da) < min(db) or max(db) < min(da):
            return False
    return True


def half_extent_x(length: float, width: float, heading: float) -> float:
    """Half of a rectangle's extent along the road's x."""
    return half_extents(length, width, heading)[0]


class Actor:
    """One road user during a run: its state, its pending events and whether it is revealed."""

    def __init__(self, spec: ActorSpec, track: bool = False) -> None:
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
        self._since: dict[Any, float] = {}  # event (or leaf) key: when its condition first held
        self._last: dict[Any, bool] = {}  # edge-triggered keys: their condition last time
        self._edged: set[Any] = set()  # edge-triggered keys whose edge has come
        self._sync: Sync | None = None
        self._keep: Keep | None = None
        self._follow: ActorEvent | None = None  # a continuous speed relative to the ego
        # storyboard states, kept only when a trigger refers to another event
        own = any(leaf.after is not None for e in spec.events for leaf in e.when.leaves())
        self._track = track or own
        # the watched actors, run here exactly as the loop runs them (states of their events)
        self._ghosts = {w.name: Actor(w, track=True) for w in spec.watched}
        self._still_since: float | None = None
        self._started: set[int] = set()
        self._ended: set[int] = set()
        self._claims: dict[int, set[str]] = {}
        self._owner: dict[str, int] = {}
        self.stopped = False  # a stop event has fired: the run ends here
        self._t, self._step = 0.0, 0.0
        # the ego's odometer (by reference point) and rest, kept only when a trigger reads them
        leaves = [leaf for e in spec.events for leaf in e.when.leaves()]
        self._odometer = {x.ego_offset: 0.0 for x in leaves if x.ego_travelled is not None}
        self._ego_last: dict[float, tuple[float, float]] = {}
        self._rest = any(x.ego_standstill is not None for x in leaves)
        self._ego_rest_since: float | None = None

    def __deepcopy__(self, memo: dict[int, Any]) -> Actor:
        """An independent actor in the same state (a bench fork), without the generic deep
        copy's walk: its attributes are immutable (frozen specs, states and events, numbers)
        or containers of immutable items, copied one level, except `_claims` (sets in a dict)
        and the watched actors' ghosts (actors)."""
        twin = Actor.__new__(Actor)
        memo[id(self)] = twin
        attributes = self.__dict__.copy()
        for name, value in attributes.items():
            if isinstance(value, list | dict | set):
                attributes[name] = value.copy()
        attributes["_claims"] = {i: set(parts) for i, parts in self._claims.items()}
        attributes["_ghosts"] = {n: copy.deepcopy(g, memo) for n, g in self._ghosts.items()}
        twin.__dict__ = attributes
        return twin

    @property
    def is_free(self) -> bool:
        """No event pending and no motion program under way (distance keeping, synchronisation,
        a speed following the ego's, shaped transition, path): from now on the actor moves as its
        state propagates."""
        st = self.state
        return not (
            self._pending
            or self._sync is not None
            or self._keep is not None
            or self._follow is not None
            or st.speed_profile is not None
            or st.lateral_profile is not None
            or st.following is not None
        )

    def near_face_x(self) -> float:
        """x of the footprint's face nearest to an ego coming from -x."""
        s = self.state
        return s.x - half_extent_x(self.spec.length, self.spec.width, s.heading)

    def update(self, t: float, gap: float, ego: EgoView | None = None) -> None:
        """Fire the events (in file order) and the reveal whose triggers hold at `t` and `gap`
        (and `ego`, for the triggers that read it), then steer a synchronisation under way."""
        if self._ghosts:
            if ego is None:
                raise ValueError("this actor watches others: give the ego's state")
            for ghost in self._ghosts.values():
                ghost.update(t, ghost.near_face_x() - ego.x_front, ego)
        still = self.state.speed == 0.0 and self.state.lateral_speed == 0.0
        if not still:
            self._still_since = None
        elif self._still_since is None:
            self._still_since = t
        self._step, self._t = t - self._t, t  # the communication step (0 at the first)
        if ego is not None:
            self._watch_ego(t, ego)
        if self._track:
            self._settle()
        for i in list(self._pending):
            event = self.spec.events[i]
            if self._fires(i, event.when, t, gap, ego):
                if event.accel is not None or event.speed is not None:
                    self._follow = event if event.continuous else None
                if event.relative_to is not None:
                    event = self._absolute(event, ego)
                self.state = apply_event(self.state, event)
                if event.keep is not None:
                    self._keep, self._follow = event.keep, None
                elif event.accel is not None or event.speed is not None:
                    self._keep = None  # a later speed change takes the motion over
                self._pending.remove(i)
                self.fired.append((t, i))
                self.stopped = self.stopped or event.stop
                if event.sync is not None:
                    self._sync = event.sync
                if self._track:
                    self._claim(i, event)
        if not self.revealed and self.spec.visible is not None:
            self.revealed = self.spec.visible.fired(t, gap)
        if self._sync is not None and ego is not None:
            self._steer_sync(self._sync, ego)
        if self._keep is not None and ego is not None:
            self._hold(self._keep, ego)
        if self._follow is not None:
            follow = self._absolute(self._follow, ego)
            if follow.accel is None:
                self.state = replace(
                    self.state, speed=follow.speed, accel=0.0, target_speed=None, speed_profile=None
                )
            else:  # at most |accel| towards the target as it is now
                self.state = _apply_basic(self.state, follow)

    def _watch_ego(self, t: float, ego: EgoView) -> None:
        """Keep the ego's odometer (chords of each reference point read) and when it came to
        rest, for the triggers that read them."""
        for offset in self._odometer:
            here = ego.point(offset)
            last = self._ego_last.get(offset)
            if last is not None:
                self._odometer[offset] += math.hypot(here[0] - last[0], here[1] - last[1])
            self._ego_last[offset] = here
        if self._rest:
            if ego.speed >= EGO_REST_SPEED:
                self._ego_rest_since = None
            elif self._ego_rest_since is None:
                self._ego_rest_since = t

    def _collides(self, when: Trigger, ego: EgoView | None) -> bool:
        """Whether this actor's footprint overlaps the ego's (or the watched actor's)."""
        st = self.state
        mine = (st.x, st.y, st.heading, self.spec.length, self.spec.width)
        if when.actor is not None:
            o = self._ghosts[when.actor]
            other = (o.state.x, o.state.y, o.state.heading, o.spec.length, o.spec.width)
        else:
            if ego is None:
                raise ValueError("a collision with the ego needs the ego's state")
            cx, cy = ego.point(0.5 * ego.length)
            other = (cx, cy, ego.yaw, ego.length, ego.width)
        return rectangles_overlap(mine, other)

    def _absolute(self, event: ActorEvent, ego: EgoView | None) -> ActorEvent:
        """The event with its relative speed target made absolute at this moment."""
        if event.relative_to == "ego" and ego is None:
            raise ValueError("a speed relative to the ego needs the ego's state")
        base = ego.speed if event.relative_to == "ego" else self.state.speed  # type: ignore
        target = base * event.speed if event.factor else base + event.speed  # type: ignore
        return replace(event, speed=max(0.0, target), relative_to=None, factor=False)

    def _hold(self, keep: Keep, ego: EgoView) -> None:
        d = keep.distance if keep.distance is not None else keep.time_gap * ego.speed  # type: ignore
        half = half_extent_x(self.spec.length, self.spec.width, self.state.heading)
        if keep.max_accel is not None:
            self._approach(keep, x_target=self._keep_x(keep, ego, d, half), v_ref=ego.speed)
            return
        x = self._keep_x(keep, ego, d, half)
        self.state = replace(
            self.state, x=x, speed=ego.speed, accel=0.0, target_speed=None, speed_profile=None
        )
        if not keep.continuous:
            self._keep = None

    def _approach(self, keep: Keep, x_target: float, v_ref: float) -> None:
        """Towards `x_target` (moving at `v_ref`) in minimum time within the keep's limits."""
        st, h = self.state, self._step
        e = x_target - st.x
        a = keep.max_decel if e > 0.0 else keep.max_accel
        # the speed that, held for the step to come, still stops on the place at a
        closing = math.sqrt((a * h) ** 2 + 2.0 * a * abs(e)) - a * h  # type: ignore[operator]
        want = v_ref + math.copysign(closing, e)
        want = max(0.0, want if keep.max_speed is None else min(keep.max_speed, want))
        accel = keep.max_accel if want > st.speed else -keep.max_decel  # type: ignore[operator]
        self.state = replace(
            st,
            accel=0.0 if want == st.speed else accel,
            target_speed=None if want == st.speed else want,
            speed_profile=None,
        )

    @staticmethod
    def _keep_x(keep: Keep, ego: EgoView, d: float, half: float) -> float:
        """Where the kept actor's centre belongs now."""
        if keep.behind and keep.freespace:
            return ego.point(ego.length)[0] - d - half
        if keep.behind:
            return ego.point(keep.ego_offset)[0] - d
        if keep.freespace:
            return ego.x_front + d + half
        return ego.point(keep.ego_offset)[0] + d

    def _claim(self, i: int, event: ActorEvent) -> None:
        """Event i started: the parts of the motion it now drives."""
        parts = {
            "speed": event.accel is not None or event.speed is not None,
            "keep": event.keep is not None,
            "follow": event.continuous,
            "lateral": event.y is not None,
            "sync": event.sync is not None,
            "path": event.path is not None,
        }
        self._claims[i] = {k for k, v in parts.items() if v}
        for part in self._claims[i]:
            self._owner[part] = i
        self._started.add(i)

    def _settle(self) -> None:
        """Mark ended the events whose motion has settled (or been taken over by a later one)."""
        idle = {
            "speed": self.state.speed_profile is None and self.state.accel == 0.0,
            "lateral": self.state.lateral_profile is None,
            "sync": self._sync is None,
            "keep": self._keep is None,
            "follow": self._follow is None,
            "path": self.state.following is None,
        }
        for i in self._started - self._ended:
            if all(self._owner.get(p) != i or idle[p] for p in self._claims[i]):
                self._ended.add(i)

    def _fires(self, i: Any, when: Trigger, t: float, gap: float, ego: EgoView | None) -> bool:
        """Whether `when` fires now; `i` keys its delay and edge state (an event, a leaf)."""
        if when.plain:
            return when.fired(t, gap)
        if when.any_of:
            held = [
                [self._fires((i, g, c), leaf, t, gap, ego) for c, leaf in enumerate(group)]
                for g, group in enumerate(when.any_of)
            ]
            return any(all(group) for group in held)
        if when.after is not None:
            owner = self if when.actor is None else self._ghosts[when.actor]
            holds = when.after in (owner._started if when.started else owner._ended)
        elif when.standstill is not None:
            since = self._still_since
            holds = since is not None and t - since >= when.standstill - 1e-9
        elif when.ego_standstill is not None:
            since = self._ego_rest_since
            holds = since is not None and t - since >= when.ego_standstill - 1e-9
        elif when.ego_travelled is not None:
            holds = when._below(self._odometer[when.ego_offset], when.ego_travelled)
        elif when.collision:
            holds = self._collides(when, ego)
        elif when.variable is not None:
            value = self.variable(when.variable, when.var_initial)
            holds = var_rule_holds(when.var_rule, value, when.var_value)
        else:
            holds = when.holds(t, gap, ego, self.state)
        if (when.rising or when.falling) and i not in self._edged:
            before, self._last[i] = self._last.get(i), holds
            rose = before is False and holds
            fell = before is True and not holds
            if not ((when.rising and rose) or (when.falling and fell)):
                return False
            self._edged.add(i)
            holds = True  # the edge has come: it latches
        if holds and i not in self._since:
            self._since[i] = t
        return i in self._since and t >= self._since[i] + when.delay - 1e-9

    def _steer_sync(self, sync: Sync, ego: EgoView) -> None:
        st = self.state
        d_master = sync.ego_x - ego.point(sync.ego_offset)[0]
        c, s = math.cos(st.heading), math.sin(st.heading)
        d_own = (sync.point[0] - st.x) * c + (sync.point[1] - st.y) * s
        if d_master <= 0.0 or d_own <= 0.0 or ego.speed <= 0.0:
            self._sync = None  # the master has arrived (or cannot): the action ends
            return
        if sync.final_speed is None:
            speed = d_own * ego.speed / d_master
        elif d_own * ego.speed >= sync.final_speed * d_master:
            speed, self._sync = sync.final_speed, None
        else:
            return
        self.state = replace(st, speed=speed, accel=0.0, target_speed=None, speed_profile=None)

    def variable(self, name: str, initial: float) -> float:
        """A storyboard variable now: `initial` changed by the variable events fired so far by
        this actor and its watched ones, in the order (time, actor name, event index)."""
        fired = [
            (t, a.spec.name, i, a.spec.events[i])
            for a in (self, *self._ghosts.values())
            for t, i in a.fired
            if a.spec.events[i].variable == name
        ]
        value = initial
        for _, _, _, e in sorted(fired, key=lambda f: f[:3]):
            if e.set_to is not None:
                value = e.set_to
            elif e.add is not None:
                value += e.add
            else:
                value *= e.multiply  # type: ignore[operator]
        return value

    def advance(self, h: float) -> None:
        self.state = propagate(self.state, h)
        for ghost in self._ghosts.values():
            ghost.advance(h)
