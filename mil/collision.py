"""Collision and clearance between oriented rectangular footprints (ego against every actor).

Between two communication points the ego's pose is interpolated linearly and each actor's state
is propagated exactly; the check runs at `step` (1 ms) wherever the two footprints could touch
within the interval (a bounding-circle test decides), so a contact is found to 1 ms. The impact
speed is the norm of the relative velocity over ground at the first contact.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from models.actors import ActorSpec, ActorState, propagate

Point = tuple[float, float]
NEAR = 2.0  # m: below this clearance the smallest distance is also sampled at `step`


def corners(cx: float, cy: float, yaw: float, length: float, width: float) -> list[Point]:
    """The rectangle's corners, counter-clockwise, from the front-left."""
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = 0.5 * length, 0.5 * width
    out = []
    for lx, ly in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)):
        out.append((cx + c * lx - s * ly, cy + s * lx + c * ly))
    return out


def _separated_on_axes(a: Sequence[Point], b: Sequence[Point]) -> bool:
    for i in range(2):
        (x0, y0), (x1, y1) = a[i], a[i + 1]
        nx, ny = y0 - y1, x1 - x0
        pa = [nx * x + ny * y for x, y in a]
        pb = [nx * x + ny * y for x, y in b]
        if max(pa) < min(pb) or max(pb) < min(pa):
            return True
    return False


def intersect(a: Sequence[Point], b: Sequence[Point]) -> bool:
    """Whether two rectangles (corner lists) overlap or touch (separating-axis test)."""
    return not (_separated_on_axes(a, b) or _separated_on_axes(b, a))


BoxFrame = tuple[float, float, float, float, float, float, float, float]


def _box_frame(box: Sequence[Point]) -> BoxFrame:
    """The frame of the rectangle `box` (corners as `corners` gives them): its centre, its
    edge vectors along the length and the width, and their lengths (computed once per box)."""
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = box
    ux, uy = x0 - x1, y0 - y1  # along the length
    vx, vy = x0 - x3, y0 - y3  # along the width
    return 0.5 * (x0 + x2), 0.5 * (y0 + y2), ux, uy, math.hypot(ux, uy), vx, vy, math.hypot(vx, vy)


def _point_box(p: Point, frame: BoxFrame) -> float:
    """Distance from p to the rectangle: to an axis-aligned box in the rectangle's own frame.

    Far from the origin (1e20 m) the corners' differences round to 0: such an edge has no
    direction, and the box is taken as its centre along it."""
    cx, cy, ux, uy, lu, vx, vy, lv = frame
    dx, dy = p[0] - cx, p[1] - cy
    u = (dx * ux + dy * uy) / lu if lu > 0.0 else math.hypot(dx, dy)
    v = (dx * vx + dy * vy) / lv if lv > 0.0 else 0.0
    return math.hypot(max(abs(u) - 0.5 * lu, 0.0), max(abs(v) - 0.5 * lv, 0.0))


def distance(a: Sequence[Point], b: Sequence[Point]) -> float:
    """Smallest distance between two rectangles; 0 when they overlap.

    Two disjoint convex polygons are closest at a vertex of one of them."""
    if intersect(a, b):
        return 0.0
    fa, fb = _box_frame(a), _box_frame(b)
    return min(min(_point_box(p, fb) for p in a), min(_point_box(p, fa) for p in b))


def _nearest_corner(q: tuple[float, ...], frame: BoxFrame) -> float:
    """`min(_point_box(p, frame) for p in corners)` of flattened corners, with the same
    arithmetic per corner and the same order of comparison."""
    cx, cy, ux, uy, lu, vx, vy, lv = frame
    half_u, half_v = 0.5 * lu, 0.5 * lv
    best = math.inf
    for j in (0, 2, 4, 6):
        dx, dy = q[j] - cx, q[j + 1] - cy
        u = (dx * ux + dy * uy) / lu if lu > 0.0 else math.hypot(dx, dy)
        v = (dx * vx + dy * vy) / lv if lv > 0.0 else 0.0
        d = math.hypot(max(abs(u) - half_u, 0.0), max(abs(v) - half_v, 0.0))
        if j == 0 or d < best:
            best = d
    return best


def _separated(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """`_separated_on_axes` of two corner lists flattened to (x0, y0, .., x3, y3)."""
    ax0, ay0, ax1, ay1, ax2, ay2, ax3, ay3 = a
    bx0, by0, bx1, by1, bx2, by2, bx3, by3 = b
    for x0, y0, x1, y1 in ((ax0, ay0, ax1, ay1), (ax1, ay1, ax2, ay2)):
        nx, ny = y0 - y1, x1 - x0
        pa0, pa1 = nx * ax0 + ny * ay0, nx * ax1 + ny * ay1
        pa2, pa3 = nx * ax2 + ny * ay2, nx * ax3 + ny * ay3
        pb0, pb1 = nx * bx0 + ny * by0, nx * bx1 + ny * by1
        pb2, pb3 = nx * bx2 + ny * by2, nx * bx3 + ny * by3
        if max(pa0, pa1, pa2, pa3) < min(pb0, pb1, pb2, pb3) or max(pb0, pb1, pb2, pb3) < min(
            pa0, pa1, pa2, pa3
        ):
            return True
    return False


def _flat_corners(
    cx: float, cy: float, yaw: float, length: float, width: float
) -> tuple[float, ...]:
    """`corners` flattened to (x0, y0, .., x3, y3), with the same arithmetic."""
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = 0.5 * length, 0.5 * width
    return (
        cx + c * hl - s * hw,
        cy + s * hl + c * hw,
        cx + c * -hl - s * hw,
        cy + s * -hl + c * hw,
        cx + c * -hl - s * -hw,
        cy + s * -hl + c * -hw,
        cx + c * hl - s * -hw,
        cy + s * hl + c * -hw,
    )


def _flat_frame(q: tuple[float, ...]) -> BoxFrame:
    """`_box_frame` of flattened corners."""
    x0, y0, x1, y1, x2, y2, x3, y3 = q
    ux, uy = x0 - x1, y0 - y1
    vx, vy = x0 - x3, y0 - y3
    return 0.5 * (x0 + x2), 0.5 * (y0 + y2), ux, uy, math.hypot(ux, uy), vx, vy, math.hypot(vx, vy)


def rect_distance(
    a: tuple[float, float, float, float, float], b: tuple[float, float, float, float, float]
) -> float:
    """`distance(corners(*a), corners(*b))` of two rectangles given as (cx, cy, yaw, length,
    width), bit for bit, without the corner lists and generators (the monitor's inner loop)."""
    qa, qb = _flat_corners(*a), _flat_corners(*b)
    if not (_separated(qa, qb) or _separated(qb, qa)):
        return 0.0
    fa, fb = _flat_frame(qa), _flat_frame(qb)
    return min(_nearest_corner(qa, fb), _nearest_corner(qb, fa))


@dataclass(frozen=True)
class EgoSample:
    """The ego's footprint centre, yaw and velocity over ground (road frame) at one instant."""

    t: float
    x: float
    y: float
    yaw: float
    vx: float
    vy: float


@dataclass(frozen=True)
class Contact:
    t: float
    actor: str
    impact_speed: float


class CollisionMonitor:
    """Tracks the first contact and the smallest footprint clearance over a run."""

    def __init__(
        self, ego_length: float, ego_width: float, actors: Sequence[ActorSpec], step: float = 1e-3
    ) -> None:
        self.ego_length, self.ego_width = ego_length, ego_width
        self.actors = tuple(actors)
        self.step = step
        self.contact: Contact | None = None
        self.min_distance = math.inf
        # False: only contacts count (what-if probes); min_distance is then a lower bound
        self.track_distance = True
        self._ego_r = 0.5 * math.hypot(ego_length, ego_width)
        self._r = tuple(0.5 * math.hypot(a.length, a.width) for a in self.actors)

    def __deepcopy__(self, memo: dict[int, Any]) -> CollisionMonitor:
        """An independent monitor in the same state (a bench fork): every attribute is
        immutable (numbers, tuples, frozen specs and contact), so a shallow copy is one."""
        twin = copy.copy(self)
        memo[id(self)] = twin
        return twin

    def _sample(self, x: float, y: float, yaw: float, i: int, st: ActorState) -> tuple[float, bool]:
        """Clearance to actor i and whether the footprints touch, with the ego's footprint
        centre at (x, y) and its yaw, at one instant."""
        spec = self.actors[i]
        lower = math.hypot(x - st.x, y - st.y) - self._ego_r - self._r[i]
        if lower > 0.0 and (lower >= self.min_distance or not self.track_distance):
            return lower, False
        if not self.track_distance:
            ego = corners(x, y, yaw, self.ego_length, self.ego_width)
            act = corners(st.x, st.y, st.heading, spec.length, spec.width)
            gap = _box_gap(ego, act)
            return (gap, False) if gap > 0.0 else (0.0, intersect(ego, act))
        d = rect_distance(
            (x, y, yaw, self.ego_length, self.ego_width),
            (st.x, st.y, st.heading, spec.length, spec.width),
        )
        return d, d == 0.0

    def check(self, e0: EgoSample, e1: EgoSample, states: Sequence[ActorState]) -> Contact | None:
        """Check the interval from e0 to e1 with the actors' states at e0.t; the first contact.

        The ego's pose is interpolated as `_lerp` does, inline: the samples of the interval are
        the loop's most frequent work, and the full sample is made only at a contact."""
        h = e1.t - e0.t
        n = max(1, round(h / self.step))
        ego_still = e0.x == e1.x and e0.y == e1.y and e0.yaw == e1.yaw
        dx, dy, dyaw = e1.x - e0.x, e1.y - e0.y, e1.yaw - e0.yaw
        for i, st in enumerate(states):
            d0, hit = self._sample(e0.x, e0.y, e0.yaw, i, st)
            self.min_distance = min(self.min_distance, d0)
            if hit:
                return self._record(e0, i, st)
            reach = (math.hypot(e0.vx - st.vx, e0.vy - st.vy) + abs(st.accel) * h + 5.0) * h
            if d0 > reach + self._ego_r * abs(e1.yaw - e0.yaw) + NEAR:
                continue
            if ego_still and _at_rest(st):
                continue  # every sample of the interval is the one at e0
            for k in range(1, n + 1):
                u = k / n
                s = propagate(st, u * h)
                x, y, yaw = e0.x + u * dx, e0.y + u * dy, e0.yaw + u * dyaw
                d, hit = self._sample(x, y, yaw, i, s)
                self.min_distance = min(self.min_distance, d)
                if hit:
                    return self._record(_lerp(e0, e1, u), i, s)
        return None

    def _record(self, e: EgoSample, i: int, st: ActorState) -> Contact:
        self.min_distance = 0.0
        if self.contact is None:
            speed = math.hypot(e.vx - st.vx, e.vy - st.vy)
            self.contact = Contact(t=e.t, actor=self.actors[i].name, impact_speed=speed)
        return self.contact


def _at_rest(st: ActorState) -> bool:
    """The actor stays where it is over any interval from this state."""
    return (
        st.speed == 0.0
        and st.lateral_speed == 0.0
        and st.accel == 0.0
        and st.speed_profile is None
        and st.lateral_profile is None
        and st.following is None
    )


def _box_gap(a: Sequence[Point], b: Sequence[Point]) -> float:
    """A lower bound of the distance between two polygons: the gap between their axis-aligned
    bounding boxes along the axis where it is larger (<= 0 when the boxes overlap)."""
    ax, ay = [p[0] for p in a], [p[1] for p in a]
    bx, by = [p[0] for p in b], [p[1] for p in b]
    gx = max(min(bx) - max(ax), min(ax) - max(bx))
    gy = max(min(by) - max(ay), min(ay) - max(by))
    return max(gx, gy)


def _lerp(a: EgoSample, b: EgoSample, u: float) -> EgoSample:
    return EgoSample(
        t=a.t + u * (b.t - a.t),
        x=a.x + u * (b.x - a.x),
        y=a.y + u * (b.y - a.y),
        yaw=a.yaw + u * (b.yaw - a.yaw),
        vx=a.vx + u * (b.vx - a.vx),
        vy=a.vy + u * (b.vy - a.vy),
    )
