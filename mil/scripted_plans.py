"""Scripted references for tracking tests: a lane change as a Plan, with a minimum-jerk profile.

The lateral offset follows the quintic y = W (10 s^3 - 15 s^4 + 6 s^5), s = (t - t0)/T, at a
constant forward speed. Its peak lateral acceleration is (10/sqrt(3)) W/T^2, so the duration
T for a width W and a peak a is sqrt(10 W/(sqrt(3) a)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.types import Plan

_PEAK_FACTOR = 10.0 / math.sqrt(3.0)  # max of |d2/ds2 (10 s^3 - 15 s^4 + 6 s^5)|


@dataclass(frozen=True)
class LaneChange:
    plan: Plan
    t_start: float  # when the lateral motion begins, s
    t_end: float  # when it ends, s


def lane_change_duration(width: float, ay_peak: float) -> float:
    """Duration of the quintic lane change of this width with this peak lateral acceleration."""
    return math.sqrt(_PEAK_FACTOR * abs(width) / ay_peak)


def lane_change_plan(
    speed: float,
    width: float,
    ay_peak: float,
    x0: float,
    y0: float = 0.0,
    lead_in: float = 1.0,
    settle: float = 4.0,
    dt: float = 0.01,
) -> LaneChange:
    """A lane change of `width` (left positive) starting `lead_in` s after passing x0."""
    if not (speed > 0 and ay_peak > 0 and dt > 0 and lead_in >= 0 and settle >= 0):
        raise ValueError("lane_change_plan: speed, ay_peak, dt must be positive, times >= 0")
    duration = lane_change_duration(width, ay_peak)
    t = np.arange(0.0, lead_in + duration + settle + 0.5 * dt, dt)
    s = np.clip((t - lead_in) / duration, 0.0, 1.0)
    y = y0 + width * (10 * s**3 - 15 * s**4 + 6 * s**5)
    vy = width / duration * (30 * s**2 - 60 * s**3 + 30 * s**4)
    ay = width / duration**2 * (60 * s - 180 * s**2 + 120 * s**3)
    slope = vy / speed
    heading = np.arctan(slope)
    curvature = (ay / speed**2) / (1.0 + slope**2) ** 1.5
    n = t.size
    plan = Plan(
        t=t,
        x=x0 + speed * t,
        y=y,
        vy=vy,
        ay=ay,
        heading=heading,
        curvature=curvature,
        side=1 if width > 0 else -1,
        corridor_min=np.full(n, min(y0, y0 + width) - 1.0),
        corridor_max=np.full(n, max(y0, y0 + width) + 1.0),
    )
    return LaneChange(plan=plan, t_start=lead_in, t_end=lead_in + duration)
