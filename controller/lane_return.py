"""The way back to a lane centre after a manoeuvre, and the lane-keeping reference along it.

Planning geometry (issue 20: it lived in the wiring module `controller.core`): a quintic from
the ego's lateral offset, path slope and curvature to the lane centre line, as short as keeps the
lateral acceleration within `lane_return_ay`, sampled as the lane-keeping `Plan`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P

from controller.decision import DecisionConfig
from controller.targets import ego_speed_along_road
from controller.types import EgoState, Plan

# Quintic Hermite basis on [0, 1] (coefficients in powers of the phase): value, slope and second
# derivative one at the start for the first, second and third row, all zero at the end.
_HERMITE = np.array(
    [
        [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],
        [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],
        [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],
    ]
)
_PHASE = np.linspace(0.0, 1.0, 101)
_HERMITE_ACC = np.array([P.polyval(_PHASE, P.polyder(row, 2)) for row in _HERMITE])
_RETURN_TIMES = np.arange(0.5, 10.0 + 1e-9, 0.05)  # s, candidate durations of the return


@dataclass(frozen=True)
class LaneReturn:
    """The way back to a lane centre: ``y(x) = centre + quintic`` over ``[x0, x0 + length]``,
    matching the ego's lateral offset, slope and curvature at ``x0`` and ending on the centre
    line with zero slope and curvature; the lane centre beyond."""

    centre: float
    x0: float
    length: float
    coeffs: tuple[float, ...]  # offset from the centre, in powers of (x - x0) / length

    @functools.cached_property
    def _series(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The quintic and its first two derivatives' coefficients (a plan renewed along the
        same return evaluates them again; they are made once per return)."""
        c = np.asarray(self.coeffs)
        return c, P.polyder(c), P.polyder(c, 2)

    def at(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """y, dy/dx and d2y/dx2 at the road positions x."""
        phase = np.clip((x - self.x0) / self.length, 0.0, 1.0)
        inside = (x >= self.x0) & (x <= self.x0 + self.length)
        c, c1, c2 = self._series
        y = np.where(x <= self.x0 + self.length, self.centre + P.polyval(phase, c), self.centre)
        dy = np.where(inside, P.polyval(phase, c1) / self.length, 0.0)
        ddy = np.where(inside, P.polyval(phase, c2) / self.length**2, 0.0)
        return y, dy, ddy


def lane_return(ego: EgoState, lane_centre: float, cfg: DecisionConfig) -> LaneReturn:
    """The return from where the ego is (offset, heading of its path, path curvature) to the lane
    centre, as short as keeps the lateral acceleration at the ego's speed within
    `lane_return_ay` (or within the ego's present one, when that is larger)."""
    c, s = math.cos(ego.yaw), math.sin(ego.yaw)
    v = max(ego.vx * c - ego.vy * s, cfg.lateral_min_speed)  # along the road
    vy = ego.vx * s + ego.vy * c
    ax = ego.ax * c - ego.ay * s
    ay = ego.ax * s + ego.ay * c
    offset, slope = ego.y - lane_centre, vy / v
    bend = (ay * v - vy * ax) / v**3  # d2y/dx2 of the ego's path
    # lateral acceleration (time domain, at speed v) along each candidate duration
    T = _RETURN_TIMES[:, None]
    acc = (
        offset * _HERMITE_ACC[0] / T**2
        + slope * v * _HERMITE_ACC[1] / T
        + bend * v**2 * _HERMITE_ACC[2]
    )
    peak = np.abs(acc).max(axis=1)
    ok = np.flatnonzero(peak <= max(cfg.lane_return_ay, abs(bend) * v**2) * (1.0 + 1e-9))
    duration = float(_RETURN_TIMES[ok[0] if ok.size else int(np.argmin(peak))])
    length = v * duration
    coeffs = offset * _HERMITE[0] + slope * length * _HERMITE[1] + bend * length**2 * _HERMITE[2]
    return LaneReturn(lane_centre, ego.x, length, tuple(float(k) for k in coeffs))


def lane_keeping_plan(
    ego: EgoState,
    lane_centre: float,
    lane_width: float,
    cfg: DecisionConfig,
    back: LaneReturn | None = None,
) -> Plan:
    """A reference from the ego's position at its speed along `back` (the way to the lane centre;
    without one, the lane centre itself)."""
    n = int(round(cfg.lane_keep_horizon / cfg.lane_keep_step))
    dt = cfg.lane_keep_step * np.arange(n + 1)
    v = max(ego_speed_along_road(ego), 0.0)
    x = ego.x + v * dt
    if back is None:
        y, dy, ddy = np.full(n + 1, lane_centre), np.zeros(n + 1), np.zeros(n + 1)
    else:
        y, dy, ddy = back.at(x)
    return Plan(
        t=ego.t + dt,
        x=x,
        y=y,
        vy=v * dy,
        ay=v**2 * ddy,
        heading=np.arctan(dy),
        curvature=ddy / (1.0 + dy**2) ** 1.5,
        side=0,
        corridor_min=np.full(n + 1, lane_centre - 0.5 * lane_width),
        corridor_max=np.full(n + 1, lane_centre + 0.5 * lane_width),
    )
