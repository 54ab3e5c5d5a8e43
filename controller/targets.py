"""Target selection: which tracks threaten the ego, and how each one moves.

The ego corridor is the band the ego sweeps if it keeps its lateral position and its speed:
its width plus `corridor_margin` on each side, its length the ego's own. Each track is
predicted over `horizon` seconds (along the road at constant acceleration, stopping at
standstill when it decelerates and extrapolating other accelerations for `accel_horizon` only;
across the road at constant speed). A track threatens the ego when

- its predicted footprint meets the corridor while the ego overlaps it along the road, with
  the track's lateral position swept over `conflict_time_margin` either side of that moment
  (a pedestrian walking towards the lane is selected before she enters it), or
- it is in the corridor now, ahead of the ego's rear, and the ego closes on it (or it brakes).

A car in the next lane, a pedestrian walking along the kerb and a lead at the ego's speed are
not threats. Threats are ordered most urgent first (earliest conflict, then smallest gap).

Motion classes follow the road frame: crossing when the lateral speed dominates, oncoming when
moving against the ego, stationary when slow, emergency braking when the acceleration estimate
says so (certain enough, not at track birth, for a confirmation time, and with hysteresis),
same direction otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from controller.decision import DecisionConfig
from controller.tracking import TrackEstimate
from controller.types import EgoState, MotionClass, Target
from controller.vehicle import VehicleConfig


@dataclass(frozen=True)
class Threat:
    """A target in the ego's predicted corridor."""

    target: Target
    time_to_conflict: float  # s until the predicted footprints meet; inf if not within horizon


@dataclass(frozen=True)
class TargetSelection:
    targets: tuple[Target, ...]  # every confirmed track, as the planner needs them
    threats: tuple[Threat, ...]  # the ones in the ego corridor, most urgent first


def ego_speed_along_road(ego: EgoState) -> float:
    """The ego's speed along the road's x axis (m/s)."""
    return ego.vx * math.cos(ego.yaw) - ego.vy * math.sin(ego.yaw)


def ego_front_x(ego: EgoState, vehicle: VehicleConfig) -> float:
    """Road-frame x of the ego's front bumper."""
    return ego.x + vehicle.cg_to_front * math.cos(ego.yaw)


def half_extents(length: float, width: float, heading: float) -> tuple[float, float]:
    """Half sizes along and across the road of a footprint's bounding box."""
    c, s = abs(math.cos(heading)), abs(math.sin(heading))
    return 0.5 * (length * c + width * s), 0.5 * (length * s + width * c)


class TargetSelector:
    """Turns tracks into `Target`s and picks the threats; remembers motion classes per track."""

    def __init__(self, config: DecisionConfig, vehicle: VehicleConfig) -> None:
        self._cfg = config
        self._vehicle = vehicle
        n = int(round(config.horizon / config.horizon_step))
        self._t = np.linspace(0.0, n * config.horizon_step, n + 1)
        self.reset()

    def reset(self) -> None:
        self._motion: dict[int, MotionClass] = {}
        self._braking_since: dict[int, float] = {}

    def classify(self, track: TrackEstimate, t: float) -> MotionClass:
        """Motion class of a track at time ``t`` relative to the ego lane.

        Stateful: emergency braking is entered once the (certain enough) deceleration estimate
        has stayed beyond `emergency_decel` for `emergency_confirm_time`, and left only when it
        falls below `emergency_decel_exit`.
        """
        cfg = self._cfg
        key = track.track_id
        previous = self._motion.get(key)
        if abs(track.vy) >= cfg.crossing_speed and abs(track.vy) >= abs(track.vx):
            motion = MotionClass.CROSSING
        elif track.vx <= -cfg.oncoming_speed:
            motion = MotionClass.ONCOMING
        elif track.vx < cfg.stationary_speed:
            motion = MotionClass.STATIONARY
        elif previous is MotionClass.EMERGENCY_BRAKING and track.ax <= -cfg.emergency_decel_exit:
            motion = MotionClass.EMERGENCY_BRAKING
        else:
            motion = MotionClass.SAME_DIRECTION
            confident = track.cov[2, 2] <= cfg.emergency_accel_sigma**2
            if confident and track.ax <= -cfg.emergency_decel:
                since = self._braking_since.setdefault(key, t)
                if t - since >= cfg.emergency_confirm_time - 1e-9:
                    motion = MotionClass.EMERGENCY_BRAKING
            else:
                self._braking_since.pop(key, None)
        if motion is not MotionClass.SAME_DIRECTION:
            self._braking_since.pop(key, None)
        self._motion[track.track_id] = motion
        return motion

    def select(self, tracks: Sequence[TrackEstimate], ego: EgoState) -> TargetSelection:
        """All tracks as targets and the threats among them."""
        alive = {tr.track_id for tr in tracks}
        self._motion = {k: v for k, v in self._motion.items() if k in alive}
        self._braking_since = {k: v for k, v in self._braking_since.items() if k in alive}
        front = ego_front_x(ego, self._vehicle)
        targets = tuple(self._target(tr, front, ego.t) for tr in tracks)
        threats = []
        for target in targets:
            ttc = self._time_to_conflict(target, ego, front)
            if ttc is not None:
                threats.append(Threat(target=target, time_to_conflict=ttc))
        threats.sort(key=lambda th: (th.time_to_conflict, th.target.gap, th.target.track_id))
        return TargetSelection(targets=targets, threats=tuple(threats))

    def _target(self, track: TrackEstimate, front: float, t: float) -> Target:
        hx, _ = half_extents(track.length, track.width, track.heading)
        return Target(
            track_id=track.track_id,
            x=track.x,
            y=track.y,
            vx=track.vx,
            vy=track.vy,
            ax=track.ax,
            ay=track.ay,
            length=track.length,
            width=track.width,
            heading=track.heading,
            cls=track.cls,
            motion=self.classify(track, t),
            gap=track.x - hx - front,
        )

    def _predicted_x(self, target: Target) -> np.ndarray:
        """Along-road centre over the horizon: braking runs to standstill, other accelerations
        are extrapolated for `accel_horizon` only."""
        t = self._t
        v, a = target.vx, target.ax
        if a * v < 0.0:
            t_acc = np.minimum(t, -v / a)
        else:
            t_acc = np.minimum(t, self._cfg.accel_horizon)
        return target.x + v * t_acc + 0.5 * a * t_acc**2 + (v + a * t_acc) * (t - t_acc)

    def _time_to_conflict(self, target: Target, ego: EgoState, front: float) -> float | None:
        """Seconds to the predicted conflict, inf for an in-path target, None if no threat."""
        cfg = self._cfg
        t = self._t
        v_ego = ego_speed_along_road(ego)
        hx, hy = half_extents(target.length, target.width, target.heading)
        band = 0.5 * self._vehicle.width + cfg.corridor_margin
        lo, hi = ego.y - band, ego.y + band
        ego_front = front + v_ego * t
        ego_rear = ego_front - self._vehicle.length
        x = self._predicted_x(target)
        along = (x - hx < ego_front) & (x + hx > ego_rear)
        y_early = target.y + target.vy * (t - cfg.conflict_time_margin)
        y_late = target.y + target.vy * (t + cfg.conflict_time_margin)
        across = (np.minimum(y_early, y_late) - hy < hi) & (np.maximum(y_early, y_late) + hy > lo)
        hits = np.flatnonzero(along & across)
        if hits.size:
            return float(t[hits[0]])
        in_corridor = target.y - hy < hi and target.y + hy > lo
        ahead = target.x + hx > front - self._vehicle.length
        closing = (
            v_ego - target.vx > cfg.closing_speed_min or target.ax <= -cfg.emergency_decel_exit
        )
        if in_corridor and ahead and closing:
            return math.inf
        return None
