"""What braking from now would leave: the smallest predicted gap to a target if the ego brakes.

The decision steers only where braking cannot avoid (issue 14). Table 1's distances are
thresholds with an end gap built in and, for a moving obstacle, a closing term that overstates
the need (``(v^2 - v_o^2) / 2a`` instead of the relative ``(v - v_o)^2 / 2a``); this is the
physical prediction instead: the ego keeps its present deceleration through the brake's dead
time, the new one builds up linearly over the build-up time and holds to standstill (a demand
commanded some time ago has only the rest of its dead time ahead, and once the brake acts, the
rest of its ramp at the build-up rate from the deceleration reached, not all of it again every
cycle); the braking
already commanded counts too (`pending`: the level the demands in flight give by the profile's
brake model, `controller.brake_demand`), so escalating a demand keeps what the lower one has
built up and is about to build up, rather than starting again from the present deceleration;
the target keeps its speed and its acceleration along the road, taken one sigma harder than
estimated (a young track's unknown deceleration is not bet on), and a braking target stops.
An oncoming target is not avoided by braking.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from common.constants import G
from common.geometry import half_extents
from controller.safety_distance import BrakeTiming
from controller.types import MotionClass, Target

_STEP = 0.02  # s, sampling of the prediction
_SIGMAS = 1.0  # a moving target is taken to brake this many sigmas harder than its estimate


def braking_min_gap(
    target: Target,
    v_ego: float,
    a_ego: float,
    decel: float,
    timing: BrakeTiming,
    lateral: tuple[float, float] | None = None,
    *,
    pending: Callable[[np.ndarray], np.ndarray] | None = None,
    resistance: tuple[float, float] | None = None,
) -> float:
    """Smallest gap (m, near face to front bumper) to `target` while braking at `decel` (> 0)
    from now, the ego's present deceleration `a_ego` (>= 0) acting through the dead time (what
    is left of it and of the build-up once `timing.elapsed` has passed since the demand);
    -inf for an oncoming target. With `lateral` = (ego y, half width of the ego's band), only
    the moments the target (at its lateral speed) overlaps that band count: a car cutting in
    matters from when it is in the lane; inf when it never is. `pending(t)` is the brake level
    the demands already commanded give at t s from now (`BrakeDemandLog.in_flight`): the
    deceleration is at least that plus the new demand's own build-up after a whole dead time,
    up to `decel`. With `resistance` = (c, r) the car's drag c v^2 (c in 1/m) and rolling
    resistance r (m/s^2) decelerate it too."""
    if target.motion is MotionClass.ONCOMING:
        return -math.inf
    v0 = max(v_ego, 0.0)
    a0 = max(a_ego, 0.0)
    v_obj = max(target.vx, 0.0)
    a_obj = 0.0
    if target.motion is not MotionClass.STATIONARY:  # no bet on an acceleration not yet known
        a_obj = max(target.ax - _SIGMAS * target.ax_sigma, -G)
    dead, build_up = timing.dead_left, timing.tau2
    if timing.elapsed >= timing.tau1:  # the brake acts: the rest of its ramp, from where it is
        build_up = timing.tau2 * max(1.0 - a0 / decel, 0.0)
    t_end = dead + build_up + v0 / decel + _STEP  # the ego at rest: the gap only grows
    t = np.arange(0.0, t_end + _STEP, _STEP)
    ramp = np.clip((t - dead) / max(build_up, 1e-9), 0.0, 1.0)
    decel_t = a0 + (decel - a0) * ramp
    if pending is not None:
        own = decel * np.clip((t - timing.tau1) / max(timing.tau2, 1e-9), 0.0, 1.0)
        decel_t = np.maximum(decel_t, np.minimum(pending(t) + own, decel))
    if resistance is None:
        v = np.maximum(v0 - np.concatenate(([0.0], np.cumsum(decel_t[:-1] * _STEP))), 0.0)
    else:
        v = _resisted_speed(v0, decel_t, resistance)
    x_ego = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * _STEP)))
    if a_obj < 0.0 and v_obj > 0.0:
        t_stop = v_obj / -a_obj
        tc = np.minimum(t, t_stop)
        x_obj = v_obj * tc + 0.5 * a_obj * tc**2
    else:  # an accelerating target is taken at its present speed
        x_obj = v_obj * t
    gap = target.gap + x_obj - x_ego
    if lateral is not None:
        y_ego, band = lateral
        _, hy = half_extents(target.length, target.width, target.heading)
        inside = np.abs(target.y + target.vy * t - y_ego) < band + hy
        if not inside.any():
            return math.inf
        gap = gap[inside]
    return float(np.min(gap))


def _resisted_speed(v0: float, decel: np.ndarray, resistance: tuple[float, float]) -> np.ndarray:
    """The speed at each sample braking at `decel` with drag c v^2 and rolling resistance r on
    top (the same explicit steps as without them)."""
    c, r = resistance
    v = np.empty_like(decel)
    speed = v0
    for k, a in enumerate(decel.tolist()):
        v[k] = speed
        speed = max(speed - (a + c * speed * speed + (r if speed > 0.0 else 0.0)) * _STEP, 0.0)
    return v
