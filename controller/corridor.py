"""The drivable area (paper section 3.1, eqs. 6-9): lateral bounds per sample for one evasion.

For an evasion to side s (+1 left, -1 right) the reference point A (rear-axle midpoint) must
stay between the road edges, end within `end_tolerance` (Delta y, eq. 7) of the target lane
centre, and, while the ego's footprint overlaps an obstacle's along the road (its hazard
window, see `controller.hazard`), stay clear of the obstacle's lateral extent by a margin:

- an obstacle the ego passes on its s side ("near": in or across the ego's path) bounds A on
  the -s side by its extent plus `d_near`; while alongside, the ego may not move back towards
  it (`hold`: s * v_y >= 0), so only the yawed rear corner matters:
  `d_near = max(B / (2 cos th_max), B/2 cos th + S_r sin th)`. Eq. (8) alone is the first term;
  the rear corner of a car still yawed while alongside needs the second.
- an obstacle beyond the ego on the s side ("far") bounds A on the s side. For a lane change
  that is every road user reaching at least `occupancy` into the target lane: a lane another
  road user occupies is not free while it is alongside (an oncoming car across the centre line
  occupies its own lane too). Within the lane it is one wholly beyond the ego's side. The ego
  may head towards it, so the front corner counts: `d_far = B/2 cos th + S_f sin th`.

th_max = atan(v_y_max / v_x) (eq. 9). Each bound holds at every sample whose neighbouring
interval touches the window, and `extra_margin` absorbs what happens between samples.

With `strips` (the `limit` profile) a near obstacle bounds A by the ego's footprint at the
headings it can have (`controller.hazard.strip_clearance`) over each sample's interval, from the
obstacle's position along the road then, instead of by `d_near` over the whole window: the
yawed nose needs less than the swept footprint. A heading floor at a sample (a lateral speed the
path must keep there and at the next sample, `Corridor.heading_floor`) is used where it needs
less than the heading 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from controller.hazard import EgoFootprint, HazardWindow, interval_clearance, max_reach
from controller.types import RoadInfo


@dataclass(frozen=True)
class Corridor:
    """Bounds on the reference point's lateral position per sample, for one evasion side.

    `t` is relative to the planning instant. `hold[k]` forbids lateral motion against `side`
    at sample k. `blocked` is empty when the area is open, else says where and why it closes.
    """

    t: np.ndarray
    side: int
    y_end: float
    y_min: np.ndarray
    y_max: np.ndarray
    hold: np.ndarray
    windows: tuple[HazardWindow, ...]
    blocked: str
    heading_floor: np.ndarray | None = None  # rad: |heading| towards `side` at least this


@dataclass(frozen=True)
class Strip:
    """Where an obstacle lies along the road per sample, relative to A: its near face's
    distance ahead of A (lowest and highest over the ego's possible travels) and its length."""

    near_lo: np.ndarray
    near_hi: np.ndarray
    length: float


def road_edges(road: RoadInfo) -> tuple[float, float]:
    """Right and left road edges in the road frame (y = 0 at the ego lane's centre)."""
    if road.lane_width <= 0.0 or road.lanes_left < 0 or road.lanes_right < 0:
        raise ValueError(
            f"RoadInfo: lane_width must be > 0 and lane counts >= 0, got lane_width="
            f"{road.lane_width}, lanes_left={road.lanes_left}, lanes_right={road.lanes_right}"
        )
    half = 0.5 * road.lane_width
    return -(half + road.lanes_right * road.lane_width), half + road.lanes_left * road.lane_width


def lateral_margins(ego: EgoFootprint, heading_max: float, extra: float) -> tuple[float, float]:
    """(d_near, d_far): clearance of A from an obstacle passed on the near or far side."""
    half = 0.5 * ego.width
    d_near = max(half / math.cos(heading_max), max_reach(half, ego.rear, heading_max))
    d_far = max_reach(half, max(ego.front, ego.rear), heading_max)
    return d_near + extra, d_far + extra


def build_corridor(
    t: np.ndarray,
    side: int,
    origin: float,
    y_end: float,
    edges: tuple[float, float],
    windows: tuple[HazardWindow, ...],
    ego: EgoFootprint,
    heading_max: float,
    end_tolerance: float,
    extra_margin: float,
    target_lane: tuple[float, float] | None = None,
    occupancy: float = 0.25,
    strips: Mapping[int, Strip] | None = None,
    heading_floor: np.ndarray | None = None,
) -> Corridor:
    """The drivable area for an evasion from lateral position `origin` towards `y_end`.

    `edges` (right, left) is the lateral range the ego's footprint may use: the road for a lane
    change, the ego lane for an evasion within it. `target_lane` (right, left boundary) is the
    lane a lane change ends in, None for an evasion within the lane. `origin` is where the
    evasion began (A's lateral position); the ego does not swing back past it (eq. 6's 0).
    `strips` (by track id) switch a near obstacle's bound to the footprint at the headings
    between `heading_floor` (per sample, default 0) and `heading_max`.
    """
    if side not in (1, -1):
        raise ValueError(f"build_corridor: side must be +1 or -1, got {side}")
    n = len(t)
    dt = float(t[1] - t[0])
    right, left = edges
    half = 0.5 * ego.width
    y_min = np.full(n, right + half)
    y_max = np.full(n, left - half)
    if side > 0:
        y_min = np.maximum(y_min, min(origin, y_end) - end_tolerance)
    else:
        y_max = np.minimum(y_max, max(origin, y_end) + end_tolerance)
    y_min[-1] = max(y_min[-1], y_end - end_tolerance)
    y_max[-1] = min(y_max[-1], y_end + end_tolerance)
    hold = np.zeros(n, dtype=bool)
    floor = np.zeros(n) if heading_floor is None else heading_floor
    used = np.zeros(n)  # the heading floors the bounds count on
    d_near, d_far = lateral_margins(ego, heading_max, extra_margin)
    lo_ego, hi_ego = origin - half, origin + half
    static_min, static_max = y_min.copy(), y_max.copy()
    limiting: list[tuple[int, int]] = []  # (first sample, track) of each window's bound
    for w in windows:
        k0 = max(0, math.floor(w.t_enter / dt - 1e-9))
        k1 = n - 1 if not math.isfinite(w.t_exit) else min(n - 1, math.ceil(w.t_exit / dt + 1e-9))
        if k0 > n - 1:
            continue
        ks = slice(k0, k1 + 1)
        if target_lane is not None:
            far = (
                w.y_high > target_lane[0] + occupancy
                if side > 0
                else w.y_low < target_lane[1] - occupancy
            )
        else:
            far = w.y_low >= hi_ego if side > 0 else w.y_high <= lo_ego
        if (side > 0 and np.all(static_min[ks] >= w.y_high + d_far)) or (
            side < 0 and np.all(static_max[ks] <= w.y_low - d_far)
        ):
            continue  # the edges keep the ego clear of it at any heading (a car in another lane)
        if far and side > 0:
            y_max[ks] = np.minimum(y_max[ks], w.y_low - d_far)
        elif far:
            y_min[ks] = np.maximum(y_min[ks], w.y_high + d_far)
        else:
            near = d_near
            if strips is not None and w.track_id in strips:
                need, taken = _footprint_need(strips[w.track_id], floor, heading_max, ego)
                near = need[ks] + extra_margin
                used[ks] = np.maximum(used[ks], taken[ks])
            if side > 0:
                y_min[ks] = np.maximum(y_min[ks], w.y_high + near)
            else:
                y_max[ks] = np.minimum(y_max[ks], w.y_low - near)
            hold[ks] = True
        limiting.append((k0, w.track_id))
    closed = np.flatnonzero(y_min > y_max)
    blocked = ""
    if closed.size:
        k = int(closed[0])
        tracks = sorted({tid for k0, tid in limiting if k0 <= k})
        blocked = (
            f"drivable area to the {'left' if side > 0 else 'right'} closes at t=+{t[k]:.2f} s "
            f"(needs {y_min[k]:.2f} <= y <= {y_max[k]:.2f} m; edges {right:.2f}..{left:.2f} m, "
            f"end lane {y_end:.2f} m, tracks {tracks})"
        )
    return Corridor(
        t=t,
        side=side,
        y_end=y_end,
        y_min=y_min,
        y_max=y_max,
        hold=hold,
        windows=windows,
        blocked=blocked,
        heading_floor=None if strips is None else used,
    )


def _footprint_need(
    strip: Strip, floor: np.ndarray, heading_max: float, ego: EgoFootprint
) -> tuple[np.ndarray, np.ndarray]:
    """Per sample k, the clearance A needs from the obstacle over [t_k, t_{k+1}]: the largest
    `interval_clearance` over the headings the path may have there (it is monotone in the
    heading on each piece, so the ends and a few points between bound it). With the floor
    from sample 1 on where it needs less than heading 0; also the floors taken (0: none)."""
    lo = np.minimum(strip.near_lo, np.append(strip.near_lo[1:], strip.near_lo[-1]))
    hi = np.maximum(strip.near_hi, np.append(strip.near_hi[1:], strip.near_hi[-1]))
    grid = np.linspace(0.0, 1.0, 5)[:, None]

    def need(start: np.ndarray) -> np.ndarray:
        heading = start + grid * (heading_max - start)
        return np.max(interval_clearance(ego, lo, hi, strip.length, heading), axis=0)

    at_zero = need(np.zeros_like(floor))
    floored = need(np.minimum(floor, heading_max))
    better = floored < at_zero - 1e-9
    better[0] = False
    return np.where(better, floored, at_zero), np.where(better, floor, 0.0)
