"""The paper's safety distances (section 2.1, Table 1, eqs. 1-4) and inverse TTC (eq. 5), in SI.

The paper prints Table 1 and eq. 1 with speeds in km/h (factors 1/3.6, 1/7.2 and 25.92);
here every speed is in m/s, every distance in m, deceleration in m/s^2 (positive numbers) and
time in s. Per obstacle motion state the model gives three distances, measured from the ego's
front bumper to the obstacle's near face:

- ``L_w`` the warning distance (``L_b`` plus the distance driven in the driver's reaction time),
- ``L_b`` the distance at which braking at ``a_min`` must start,
- ``L_s`` the least distance at which braking at ``a_max`` still avoids the obstacle.

`stationary_form`, `moving_form` and `braking_form` are the printed rows of Table 1, unchanged.
`safety_distances` is what the decision uses; it adds three physical corrections the printed
rows lack (each is a no-op in the regime the paper derives them for):

- the closing part never goes below zero: an obstacle faster than the ego needs only ``D_safe``
  (the printed moving row would go negative, and ``L_b < L_s``);
- a braking obstacle needs at least what the same obstacle at constant speed needs: the printed
  braking row compares only the two stopping points, and for a gently braking obstacle the
  closest approach happens earlier, when the speeds match (the moving row);
- the printed rows assume the brake is not yet applied; when the ego already decelerates, the
  brake delays cost less distance (`ego_travel`). Without this, braking at ``a_min`` that is
  under way looks like a late start, full braking comes early and the car stops far short.

Table 3, front-car row (ego 25 m/s, lead 16.7 m/s braking at 7 m/s^2, ``a_min = 4``,
``a_max = 7``, ``tau1 = 0.35 s``, ``tau2 = 0.3 s``): ``L_b = 75.72 m`` (paper 75.7),
``L_s = 42.24 m`` (paper 42.3).

Table 3, pedestrian row: the paper prints ``L_b = 67.6 m`` and ``L_s = 41.1 m`` for the ego at
22.2 m/s and a pedestrian who does not move along the road (a stationary obstacle for the
longitudinal model). These formulas give ``L_b = 79.56 m`` and ``L_s = 53.17 m`` with the same
parameters as the front-car row. The paper's pair cannot come from the printed formulas with any
non-negative delays: both of its values exceed the pure braking distances ``v^2/(2 a)``
(61.61 m and 35.20 m) by the same 6.0 m, while eq. 3 alone already gives ``D_safe = 6.86 m`` at
22.2 m/s, before the delay term ``(tau1 + tau2/2) v`` (11.1 m) is added. The paper must have used
other, unpublished delays and end gap for that run (for example no brake delay and an end gap
of about 6 m). We keep one parameter set for every scenario and report both numbers; the
manoeuvre is the same either way (braking when detected at 55 m, steering at 30 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from common.constants import G
from controller.types import MotionClass


@dataclass(frozen=True)
class SafetyDistances:
    """Warning, braking-start and minimum braking distances of Table 1 (m)."""

    L_w: float
    L_b: float
    L_s: float


@dataclass(frozen=True)
class BrakeTiming:
    """The brake phases of eq. 1 and the driver reaction time for ``L_w``.

    ``tau1`` is the dead time before the brake acts, ``tau2`` the build-up time of the
    deceleration (a linear ramp), ``t_driver`` the driver's reaction time after a warning.
    ``elapsed`` is how long ago the demand being predicted was commanded (0: from now), so that a
    prediction made while braking counts only the dead time and build-up still ahead.
    """

    tau1: float
    tau2: float
    t_driver: float
    elapsed: float = 0.0

    @property
    def dead_left(self) -> float:
        """The dead time still ahead, s."""
        return max(self.tau1 - self.elapsed, 0.0)

    def __post_init__(self) -> None:
        for name in ("tau1", "tau2", "t_driver", "elapsed"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"BrakeTiming.{name} must be finite and >= 0, got {value!r}")


def _check_speed(name: str, value: float) -> None:
    if not math.isfinite(value) or value < 0.0:
        raise ValueError(f"{name} must be finite and >= 0 m/s, got {value!r}")


def _check_decel(name: str, value: float) -> None:
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite deceleration > 0 m/s^2, got {value!r}")


def d_safe(v_ego: float) -> float:
    """Eq. 3: the gap left to the obstacle at the end of braking, with ``v_ego`` in m/s."""
    _check_speed("v_ego", v_ego)
    if v_ego == 0.0:
        return 3.6
    return max(0.2364 * v_ego + 1.6109, 3.6)


def decel_limits(mu: float, a_min_nominal: float, a_max_nominal: float) -> tuple[float, float]:
    """Eq. 4 as corrected: each nominal deceleration capped at the friction limit ``mu g``.

    Returns ``(a_min, a_max)``. The paper prints ``max`` for ``a_max``; only the friction
    limit ``min`` reproduces Table 3.
    """
    if not math.isfinite(mu) or mu <= 0.0:
        raise ValueError(f"mu must be finite and > 0, got {mu!r}")
    _check_decel("a_min_nominal", a_min_nominal)
    _check_decel("a_max_nominal", a_max_nominal)
    cap = mu * G
    return min(a_min_nominal, cap), min(a_max_nominal, cap)


def stationary_form(
    v_ego: float, a_min: float, a_max: float, timing: BrakeTiming
) -> SafetyDistances:
    """Table 1 row 1 (stationary obstacle), printed form in SI."""
    _check_speed("v_ego", v_ego)
    _check_decel("a_min", a_min)
    _check_decel("a_max", a_max)
    delay = (timing.tau1 + timing.tau2 / 2.0) * v_ego
    ds = d_safe(v_ego)
    L_b = delay + v_ego**2 / (2.0 * a_min) + ds
    L_s = delay + v_ego**2 / (2.0 * a_max) + ds
    return SafetyDistances(L_w=L_b + timing.t_driver * v_ego, L_b=L_b, L_s=L_s)


def moving_form(
    v_ego: float, v_obj: float, a_min: float, a_max: float, timing: BrakeTiming
) -> SafetyDistances:
    """Table 1 row 2 (obstacle at constant speed ``v_obj`` >= 0, same direction), printed form."""
    _check_speed("v_ego", v_ego)
    _check_speed("v_obj", v_obj)
    _check_decel("a_min", a_min)
    _check_decel("a_max", a_max)
    delay = (timing.tau1 + timing.tau2 / 2.0) * (v_ego - v_obj)
    ds = d_safe(v_ego)
    L_b = delay + (v_ego**2 - v_obj**2) / (2.0 * a_min) + ds
    L_s = delay + (v_ego**2 - v_obj**2) / (2.0 * a_max) + ds
    return SafetyDistances(L_w=L_b + timing.t_driver * v_ego, L_b=L_b, L_s=L_s)


def braking_form(
    v_ego: float, v_obj: float, a_obj: float, a_min: float, a_max: float, timing: BrakeTiming
) -> SafetyDistances:
    """Table 1 row 3 (obstacle braking at ``a_obj`` > 0 to standstill), printed form in SI."""
    _check_speed("v_ego", v_ego)
    _check_speed("v_obj", v_obj)
    _check_decel("a_obj", a_obj)
    _check_decel("a_min", a_min)
    _check_decel("a_max", a_max)
    delay = timing.tau1 * v_ego + timing.tau2 / 2.0 * (v_ego - v_obj)
    obj_stop = v_obj**2 / (2.0 * a_obj)
    ds = d_safe(v_ego)
    L_b = delay + v_ego**2 / (2.0 * a_min) - obj_stop + ds
    L_s = delay + v_ego**2 / (2.0 * a_max) - obj_stop + ds
    return SafetyDistances(L_w=L_b + timing.t_driver * v_ego, L_b=L_b, L_s=L_s)


def ego_travel(
    v_ego: float, v_end: float, a: float, timing: BrakeTiming, a_ego: float = 0.0
) -> float:
    """Distance the ego covers until its speed is ``v_end``, braking at ``a`` after the delays.

    While the brake request takes effect (``tau1 + tau2/2``, eq. 1's equivalent dead time) the
    ego keeps decelerating at ``a_ego`` (its current deceleration, capped at ``a``). With
    ``a_ego = 0`` this is eq. 1.
    """
    _check_speed("v_ego", v_ego)
    _check_speed("v_end", v_end)
    _check_decel("a", a)
    if not math.isfinite(a_ego) or a_ego < 0.0:
        raise ValueError(f"a_ego must be a finite deceleration >= 0 m/s^2, got {a_ego!r}")
    delay = timing.tau1 + timing.tau2 / 2.0
    a_cur = min(a_ego, a)
    if a_cur == 0.0:
        return delay * v_ego + (v_ego**2 - v_end**2) / (2.0 * a)
    v1 = v_ego - a_cur * delay
    if v1 <= v_end:
        return (v_ego**2 - v_end**2) / (2.0 * a_cur)
    return v_ego * delay - 0.5 * a_cur * delay**2 + (v1**2 - v_end**2) / (2.0 * a)


def _braking_credit(
    form: SafetyDistances,
    v_ego: float,
    v_end: float,
    a_min: float,
    a_max: float,
    timing: BrakeTiming,
    a_ego: float,
) -> SafetyDistances:
    """Shorten a row by the distance a brake already applied saves (nothing when not braking)."""
    if a_ego == 0.0 or v_end >= v_ego:
        return form

    def credit(a: float) -> float:
        return ego_travel(v_ego, v_end, a, timing, a_ego) - ego_travel(v_ego, v_end, a, timing)

    L_b = form.L_b + credit(a_min)
    return SafetyDistances(L_w=L_b + timing.t_driver * v_ego, L_b=L_b, L_s=form.L_s + credit(a_max))


def _floor_closing(form: SafetyDistances, v_ego: float, timing: BrakeTiming) -> SafetyDistances:
    """Clamp the closing part (everything but ``D_safe`` and the driver term) at zero."""
    ds = d_safe(v_ego)
    L_b = ds + max(form.L_b - ds, 0.0)
    L_s = ds + max(form.L_s - ds, 0.0)
    return SafetyDistances(L_w=L_b + timing.t_driver * v_ego, L_b=L_b, L_s=L_s)


def safety_distances(
    motion: MotionClass,
    v_ego: float,
    v_obj: float,
    a_obj: float,
    a_min: float,
    a_max: float,
    timing: BrakeTiming,
    a_ego: float = 0.0,
) -> SafetyDistances:
    """``L_w``, ``L_b``, ``L_s`` for an obstacle ahead, by its motion class.

    ``v_obj`` is the obstacle's speed along the ego's lane and ``a_obj`` its acceleration
    (negative when braking). Stationary obstacles use row 1; same-direction and crossing
    obstacles row 2 with their along-lane speed (a crossing pedestrian is stationary along the
    lane); braking obstacles row 3, never below row 2 (see the module docstring). Oncoming
    obstacles have no safety distance: their risk is `ttc_inverse`.

    ``a_ego`` is the ego's current deceleration (>= 0). The printed rows assume the brake is not
    applied yet; once the ego brakes, the delay terms cost less (see `ego_travel`), so braking
    at ``a_min`` that is already under way is not mistaken for a late start. With ``a_ego = 0``
    the rows are unchanged.
    """
    if motion is MotionClass.ONCOMING:
        raise ValueError("oncoming obstacles have no safety distance; use ttc_inverse")
    v_along = max(v_obj, 0.0)

    def credited(form: SafetyDistances, v_end: float) -> SafetyDistances:
        return _braking_credit(form, v_ego, v_end, a_min, a_max, timing, a_ego)

    if motion is MotionClass.STATIONARY:
        form = credited(stationary_form(v_ego, a_min, a_max, timing), 0.0)
    elif motion is MotionClass.EMERGENCY_BRAKING:
        if not a_obj < 0.0:
            raise ValueError(f"a braking obstacle needs a_obj < 0, got {a_obj!r}")
        rows = (
            credited(braking_form(v_ego, v_along, -a_obj, a_min, a_max, timing), 0.0),
            credited(moving_form(v_ego, v_along, a_min, a_max, timing), v_along),
        )
        form = SafetyDistances(
            L_w=max(r.L_w for r in rows), L_b=max(r.L_b for r in rows), L_s=max(r.L_s for r in rows)
        )
    else:
        form = credited(moving_form(v_ego, v_along, a_min, a_max, timing), v_along)
    return _floor_closing(form, v_ego, timing)


def ttc_inverse(v_ego: float, v_obj: float, gap: float, gap_floor: float = 0.1) -> float:
    """Eq. 5: ``TTC^-1 = (v_ego - v_obj) / L`` (1/s), ``v_obj`` signed along the ego's heading.

    ``v_obj`` is negative for an oncoming obstacle. ``gap`` is floored at ``gap_floor`` so the
    value stays finite when the gap closes; a negative value means the gap is opening.
    """
    for name, value in (("v_ego", v_ego), ("v_obj", v_obj), ("gap", gap)):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    if not gap_floor > 0.0:
        raise ValueError(f"gap_floor must be > 0 m, got {gap_floor!r}")
    return (v_ego - v_obj) / max(gap, gap_floor)
