"""The speed an evasion plans with: braking from its start within the friction circle (issue 14).

Braking continues during an evasion up to what the friction circle leaves. Before the path is
solved its lateral acceleration is not known, but the QP's jerk limit bounds it: from about 0 at
the evasion's start it grows by at most `jerk_max` per second, so while it is still below the
planner's lateral share ``sqrt((mu g)^2 - (j t)^2)`` is surely left along the road whatever the
path. The evasion brakes with `brake_share` of that while the bound grows (its first
``a_share / j`` seconds, when an evasion given up for a car revealed in the target lane needs
the speed braked off most), commanded from the start and acting after the brake's delay (less
the part of it the ego's present deceleration shows is over), down to a floor speed; then it
steers on at the speed reached.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STEP = 0.01  # s, sampling of the profile


@dataclass(frozen=True)
class EvasionSpeed:
    """Planned speed along the road and the distance covered, sampled from the plan's start, and
    the brake demand commanded for it (m/s^2, >= 0; it acts after the brake's delay)."""

    t: np.ndarray
    v: np.ndarray
    s: np.ndarray
    demand: np.ndarray

    @classmethod
    def constant(cls, speed: float, horizon: float) -> EvasionSpeed:
        t = np.arange(0.0, horizon + 1.5 * STEP, STEP)
        return cls(t, np.full_like(t, speed), speed * t, np.zeros_like(t))

    def speed(self, t: np.ndarray | float) -> np.ndarray:
        return np.interp(t, self.t, self.v)

    def travel(self, t: np.ndarray | float) -> np.ndarray:
        return np.interp(t, self.t, self.s)

    def brake_demand(self, t: np.ndarray | float) -> np.ndarray:
        """The brake demand to command at `t` (0 once the floor speed is reached)."""
        return np.interp(t, self.t, self.demand)

    def time_at(self, distance: float) -> float:
        """When the distance `distance` along the road is covered (clipped to the profile)."""
        return float(np.interp(distance, self.s, self.t))

    @property
    def lowest(self) -> float:
        return float(self.v[-1])


def braking_speed(
    speed: float,
    horizon: float,
    *,
    mu_g: float,
    since: float,
    a_share: float,
    jerk: float,
    share: float,
    delay: float,
    floor: float,
    a_now: float = 0.0,
) -> EvasionSpeed:
    """The profile from `speed` (m/s) over `horizon` (s), `since` s after the evasion began: the
    rest of the friction circle `mu_g` beside a lateral acceleration growing from 0 at `jerk` up
    to `a_share` since then, times `share`, while it grows; it acts after `delay` (shortened by
    the part of the present deceleration `a_now` already acting), down to `floor`."""
    t = np.arange(0.0, horizon + 1.5 * STEP, STEP)
    ay_bound = jerk * (t + since)
    decel = share * np.sqrt(np.maximum(mu_g**2 - ay_bound**2, 0.0))
    decel = np.where(ay_bound < a_share, decel, 0.0)
    if decel[0] > 0.0:
        delay *= min(max(1.0 - a_now / float(decel[0]), 0.0), 1.0)
    acting = np.interp(t - delay, t, decel, left=0.0)  # the demand of `delay` ago
    v = speed - np.concatenate(([0.0], np.cumsum(0.5 * (acting[1:] + acting[:-1]) * STEP)))
    floor = min(floor, speed)
    v = np.maximum(v, floor)
    s = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * STEP)))
    # the demand ends once the speed it brings (a delay later) reaches the floor
    done = np.interp(t + delay, t, v, right=float(v[-1])) <= floor + 1e-9
    return EvasionSpeed(t, v, s, np.where(done, 0.0, decel))
