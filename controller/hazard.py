"""Collision-hazard moments: when the ego's footprint overlaps an obstacle's along the road.

The paper's Table 2 (section 3.1.2) is garbled; PAPER_NOTES.md derives it from kinematics and
this module implements that derivation for every obstacle motion with one piecewise-quadratic
root finder: the ego (reference point at the rear-axle midpoint) holds its speed during the
manoeuvre; the obstacle keeps a constant longitudinal acceleration until it stands still (when
the acceleration opposes its speed) and a constant lateral speed. The gap function

    g(t) = L + (x_obj(t) - x_obj(0)) - v_ego * t

closes at the first root. While the obstacle still moves it is a quadratic (for a braking lead
`t = (-(v_e - v_o) + sqrt((v_e - v_o)^2 + 2|a_o| L)) / |a_o|`), after its stop a line
(`t = (L + x_b) / v_e`); a constant-speed or accelerating obstacle has the first root of the
quadratic (`t = L / (v_e - v_o)` when a_o = 0); an oncoming one (v_o < 0) closes at v_e + |v_o|.
A crossing obstacle (a pedestrian) has no longitudinal speed: its lateral extent over the
overlap window sets the corridor bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.geometry import half_extents
from controller.types import Target
from controller.vehicle import VehicleConfig

_EPS = 1e-12


@dataclass(frozen=True)
class EgoFootprint:
    """The ego's rectangle about its reference point A (rear-axle midpoint, paper Fig. 8).

    `front` is S_f (A to the front bumper), `rear` is S_r (A to the rear bumper), `width` is B.
    """

    front: float
    rear: float
    width: float

    @classmethod
    def from_vehicle(cls, vehicle: VehicleConfig) -> EgoFootprint:
        return cls(
            front=vehicle.lr + vehicle.cg_to_front,
            rear=vehicle.cg_to_rear - vehicle.lr,
            width=vehicle.width,
        )

    def reach_front(self, heading_max: float) -> float:
        """Largest distance ahead of A that any corner reaches with |heading| <= heading_max."""
        return max_reach(self.front, self.width / 2.0, heading_max)

    def reach_rear(self, heading_max: float) -> float:
        """Largest distance behind A that any corner reaches with |heading| <= heading_max."""
        return max_reach(self.rear, self.width / 2.0, heading_max)


def max_reach(a: float, b: float, angle_max: float) -> float:
    """max of a*cos(th) + b*sin(th) over 0 <= th <= angle_max (a corner's extent when yawed)."""
    if angle_max >= math.atan2(b, a):
        return math.hypot(a, b)
    return a * math.cos(angle_max) + b * math.sin(angle_max)


@dataclass(frozen=True)
class ObstacleMotion:
    """An obstacle's predicted footprint in the road frame (centre, half extents along x and y)."""

    x: float
    y: float
    vx: float
    ax: float
    vy: float
    half_length: float  # half extent along the road (x)
    half_width: float  # half extent across the road (y)

    @classmethod
    def from_target(cls, target: Target) -> ObstacleMotion:
        """Road-frame half extents of the target's rotated footprint; lateral speed constant."""
        half_length, half_width = half_extents(target.length, target.width, target.heading)
        return cls(
            x=target.x,
            y=target.y,
            vx=target.vx,
            ax=target.ax,
            vy=target.vy,
            half_length=half_length,
            half_width=half_width,
        )

    @property
    def t_stop(self) -> float:
        """When the longitudinal speed reaches zero (inf if the acceleration does not oppose it)."""
        if self.vx * self.ax < 0.0:
            return -self.vx / self.ax
        return math.inf

    def x_at(self, t: float) -> float:
        tc = min(t, self.t_stop)
        return self.x + self.vx * tc + 0.5 * self.ax * tc * tc

    def y_at(self, t: float) -> float:
        return self.y + self.vy * t


def gap_roots(gap: float, v_ego: float, v_obj: float, a_obj: float, t_max: float) -> list[float]:
    """Every t in [0, t_max] where g(t) = gap + x_obj(t) - x_obj(0) - v_ego*t crosses zero.

    The obstacle holds a_obj until it stands still if a_obj opposes v_obj (PAPER_NOTES.md,
    Table 2 derived). Roots are sorted; a double root (touching) counts once.
    """
    t_stop = -v_obj / a_obj if v_obj * a_obj < 0.0 else math.inf
    roots: list[float] = []
    end1 = min(t_stop, t_max)
    for t in _quadratic_roots(0.5 * a_obj, v_obj - v_ego, gap):
        if 0.0 <= t <= end1:
            roots.append(t)
    if t_stop < t_max and abs(v_ego) > _EPS:
        x_b = v_obj * t_stop + 0.5 * a_obj * t_stop * t_stop
        t = (gap + x_b) / v_ego
        if t_stop < t <= t_max:
            roots.append(t)
    return sorted(roots)


def _quadratic_roots(a: float, b: float, c: float) -> list[float]:
    """Real roots of a*t^2 + b*t + c (numerically stable form)."""
    if abs(a) < _EPS:
        return [] if abs(b) < _EPS else [-c / b]
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return []
    sq = math.sqrt(disc)
    qq = -0.5 * (b + math.copysign(sq, b))
    if abs(qq) < _EPS:
        return [0.0]
    return sorted({qq / a, c / qq})


def first_hazard_moment(
    gap: float, v_ego: float, v_obj: float, a_obj: float, t_max: float = math.inf
) -> float | None:
    """Table 2 (derived): first t >= 0 at which an ego point at `gap` behind a face reaches it.

    `gap` > 0 means the face is ahead; returns 0 when it is already reached (gap <= 0), None
    when the ego never closes it within t_max.
    """
    if gap <= 0.0:
        return 0.0
    roots = gap_roots(gap, v_ego, v_obj, a_obj, t_max)
    return roots[0] if roots else None


@dataclass(frozen=True)
class HazardWindow:
    """The time the ego's footprint overlaps an obstacle's along the road, and where it is then.

    Times are relative to the planning instant. `t_enter`/`t_exit` bound the overlap of the
    footprints' longitudinal extents (corners of the yawed ego included). `y_low`/`y_high` are
    the obstacle's lateral extent over the window; `t_exit` is inf if the overlap outlasts the
    horizon.
    """

    track_id: int
    t_enter: float
    t_exit: float
    y_low: float
    y_high: float


def hazard_window(
    track_id: int,
    obstacle: ObstacleMotion,
    ego_x: float,
    ego_speed: float,
    ego: EgoFootprint,
    heading_max: float,
    t_max: float,
) -> HazardWindow | None:
    """The first overlap window of ego (reference point at ego_x, speed ego_speed) and obstacle.

    The ego occupies [x_A - reach_rear, x_A + reach_front] along the road for any heading up to
    heading_max; the obstacle [x - half_length, x + half_length]. They overlap while the centre
    offset r(t) = x_obj(t) - x_A(t) lies strictly inside (lower, upper). None if they do not
    overlap in [0, t_max] (t_max finite: the planning horizon).
    """
    if not math.isfinite(t_max) or t_max <= 0.0:
        raise ValueError(f"hazard_window: t_max must be a finite horizon > 0, got {t_max}")
    upper = ego.reach_front(heading_max) + obstacle.half_length
    lower = -(ego.reach_rear(heading_max) + obstacle.half_length)
    r0 = obstacle.x - ego_x
    v, a = obstacle.vx, obstacle.ax
    events = sorted(
        gap_roots(r0 - upper, ego_speed, v, a, t_max)
        + gap_roots(r0 - lower, ego_speed, v, a, t_max)
    )
    # The inside/outside status is constant between consecutive crossings: test mid-points.
    bounds = [0.0, *events, t_max]
    t_enter: float | None = None
    t_exit = math.inf
    for t0, t1 in zip(bounds[:-1], bounds[1:], strict=True):
        mid = _offset(obstacle, ego_x, ego_speed, 0.5 * (t0 + t1)) if t1 > t0 else None
        now_inside = mid is not None and lower < mid < upper
        if t_enter is None and now_inside:
            t_enter = t0
        elif t_enter is not None and mid is not None and not now_inside:
            t_exit = t0
            break
    if t_enter is None:
        return None
    return _window(track_id, obstacle, t_enter, t_exit, t_max)


def _window(
    track_id: int, obstacle: ObstacleMotion, t_enter: float, t_exit: float, t_max: float
) -> HazardWindow:
    """The window from `t_enter` to `t_exit`, laterally the obstacle's extent over it (to the
    horizon `t_max` at most)."""
    ys = (obstacle.y_at(t_enter), obstacle.y_at(min(t_exit, t_max)))
    return HazardWindow(
        track_id=track_id,
        t_enter=t_enter,
        t_exit=t_exit,
        y_low=min(ys) - obstacle.half_width,
        y_high=max(ys) + obstacle.half_width,
    )


def _offset(obstacle: ObstacleMotion, ego_x: float, ego_speed: float, t: float) -> float:
    return obstacle.x_at(t) - (ego_x + ego_speed * t)


def braking_hazard_window(
    track_id: int,
    obstacle: ObstacleMotion,
    ego_x: float,
    travel: tuple[np.ndarray, np.ndarray],
    ego: EgoFootprint,
    heading_max: float,
    t_max: float,
) -> HazardWindow | None:
    """`hazard_window` for an ego that brakes along the road: `travel` = (times from now, the
    distance covered by then), sampled finely. The window is widened by one sample on each
    side (it may only start earlier and end later)."""
    if not math.isfinite(t_max) or t_max <= 0.0:
        raise ValueError(f"hazard_window: t_max must be a finite horizon > 0, got {t_max}")
    t, covered = travel
    step = float(t[1] - t[0])
    upper = ego.reach_front(heading_max) + obstacle.half_length
    lower = -(ego.reach_rear(heading_max) + obstacle.half_length)
    t_obj = np.minimum(t, obstacle.t_stop)
    x_obj = obstacle.x + obstacle.vx * t_obj + 0.5 * obstacle.ax * t_obj**2
    offset = x_obj - (ego_x + covered)
    inside = (offset > lower) & (offset < upper) & (t <= t_max)
    if not inside.any():
        return None
    k_enter = int(np.argmax(inside))
    after = np.flatnonzero(~inside[k_enter:])
    t_enter = max(float(t[k_enter]) - step, 0.0)
    t_exit = float(t[k_enter + after[0]]) if after.size else math.inf
    return _window(track_id, obstacle, t_enter, t_exit, t_max)


def strip_clearance(
    ego: EgoFootprint, near: np.ndarray, far: np.ndarray, heading: np.ndarray
) -> np.ndarray:
    """How far A must stay beside an obstacle that occupies the strip [near, far] ahead of A
    along the road, with the ego yawed by `heading` (rad, >= 0) towards the side it passes on:
    minus the lateral offset from A of the ego's lowest point over the strip (the `limit`
    profile's footprint at the planned heading, instead of swept over all headings).

    The ego's edge facing the obstacle, body points (u, -B/2) for -S_r <= u <= S_f, lies at
    (u cos th + B/2 sin th, u sin th - B/2 cos th) from A; over the strip the lowest of its points
    is the rearmost, u = (near - B/2 sin th) / cos th, clipped to the bumpers (conservative
    where only a corner reaches in). -inf where no corner reaches the strip. Arrays broadcast.
    """
    c, s = np.cos(heading), np.sin(heading)
    half = 0.5 * ego.width
    front = ego.front * c + half * s  # the facing front corner, the ego's foremost point
    rear = -(ego.rear * c + half * s)  # the far rear corner, its rearmost
    u = np.clip((near - half * s) / c, -ego.rear, ego.front)
    need = half * c - u * s
    return np.where((near < front) & (far > rear), need, -np.inf)


def interval_clearance(
    ego: EgoFootprint,
    near_lo: np.ndarray,
    near_hi: np.ndarray,
    length: float,
    heading: np.ndarray,
) -> np.ndarray:
    """`strip_clearance` over every position of a strip of `length` whose near face lies
    between `near_lo` and `near_hi` ahead of A: the need falls as the strip lies further ahead,
    so the largest is at the nearest position where it still overlaps. Arrays broadcast."""
    c, s = np.cos(heading), np.sin(heading)
    rear = -(ego.rear * c + 0.5 * ego.width * s)
    d = np.maximum(near_lo, rear - length + 1e-9)
    need = strip_clearance(ego, d, d + length, heading)
    return np.where(d <= near_hi, need, -np.inf)
