"""The online last-point-to-brake / last-point-to-steer test (issue 15, the `limit` profile).

Instead of acting at the fixed safety distances, the `limit` profile acts at the latest moment
from which the best action still avoids with margin. Every cycle, on the controller's own
models, it asks whether waiting `last_point_lookahead` seconds would still leave a way out:

- braking: the ego and every in-lane threat moved on by the look-ahead (the ego at its present
  deceleration), full braking from there (`controller.decision.full_braking`: the full demand,
  the brake's dead time and build-up and, with `full_brake_share`, the car's drag) still leaves
  `brake_margin`;
- steering (asked only when braking could not wait): the planner still finds an evasion, whose
  predicted clearance holds, from that later state.

When braking could not wait but braking from now still avoids, this is the last point to brake.
The decision brakes there (the threats are critical) unless steering's last point comes more
than `brake_preference` later, i.e. the planner still finds an evasion from the state that much
later: then the best action is steering and the threats stay a warning until its last point.
This waiting is only for stopped threats: a moving one is moved on at its present velocity, and
a braking car's stop (its deceleration estimate lags there) can close the way out between two
cycles. Up to `brake_first_speed` (UN R152's range, where an AEBS is asked to brake), for a
moving threat and with `brake_preference` 0, braking is taken wherever it avoids (issue 14's
order). Otherwise the threats stay at most a warning (the warnings stay as they are) until
neither braking nor an evasion could wait, and the decision evades, else pre-crash brakes.
Oncoming threats keep their TTC^-1 levels.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from controller.brake_outcome import braking_min_gap
from controller.decision import (
    DecisionConfig,
    RiskAssessment,
    RiskLevel,
    full_braking,
    target_risk,
)
from controller.types import EgoState, MotionClass, Target


@dataclass(frozen=True)
class LastPoint:
    """What waiting the look-ahead would leave: the smallest gap full braking from then keeps
    (m, over all in-lane threats), whether braking could wait (that gap keeps `brake_margin`),
    whether braking from now avoids, and whether an evasion from then is still found."""

    brake_gap: float
    brake_waits: bool
    brake_now_avoids: bool
    steer_later: bool | None  # None: not asked (braking could wait, or avoids from now)
    steer_waits: bool = False  # at the last point to brake, an evasion is found a preference later

    @property
    def act_now(self) -> bool:
        """The last point to brake (braking avoids now, not later) unless steering can wait
        longer than `brake_preference`, or the last point to steer."""
        if self.brake_waits or self.steer_waits:
            return False
        return self.brake_now_avoids or self.steer_later is False


def advanced(target: Target, v_ego: float, dt: float) -> Target:
    """The target `dt` later at its present velocity, its gap closed by the relative speed."""
    return replace(
        target,
        x=target.x + target.vx * dt,
        y=target.y + target.vy * dt,
        gap=target.gap - (v_ego - target.vx) * dt,
    )


def ego_advanced(ego: EgoState, dt: float) -> EgoState:
    """The ego `dt` later on its present velocity (the planner's start from there)."""
    return replace(ego, t=ego.t + dt, x=ego.x + ego.vx * dt, y=ego.y + ego.vy * dt)


def last_point(
    threats: Sequence[Target],
    ego: EgoState,
    v_ego: float,
    mu: float,
    cfg: DecisionConfig,
    a_ego: float,
    lateral: tuple[float, float],
    brake_now_gap: float,
    steer_later: Callable[[EgoState, float], bool],
    resistance: tuple[float, float] | None = None,
) -> LastPoint:
    """The last-point test of this cycle; `brake_now_gap` is the gap full braking at the friction
    limit from now keeps (`RiskAssessment.limit_gap`), `steer_later(ego_then, dt)` asks the
    planner; `resistance` (the car's drag and rolling resistance) counts with
    `full_brake_share` > 0, as in `controller.decision.assess_risk`."""
    dt = cfg.last_point_lookahead
    in_lane = [t for t in threats if t.motion is not MotionClass.ONCOMING]
    v_then = max(v_ego - a_ego * dt, 0.0)
    lat = (lateral[0] + ego.vy * dt, lateral[1])
    decel, timing = full_braking(mu, cfg)
    resist = resistance if cfg.full_brake_share > 0.0 else None
    gap = min(
        (
            braking_min_gap(
                advanced(t, v_ego, dt), v_then, a_ego, decel, timing, lat, resistance=resist
            )
            for t in in_lane
        ),
        default=float("inf"),
    )
    now_avoids = brake_now_gap >= cfg.brake_margin
    if gap >= cfg.brake_margin:
        return LastPoint(gap, True, now_avoids, None)
    if now_avoids:
        wait = cfg.brake_preference
        stationary = all(t.motion is MotionClass.STATIONARY for t in in_lane)
        steering_may_wait = wait > 0.0 and v_ego > cfg.brake_first_speed and stationary
        if steering_may_wait and steer_later(ego_advanced(ego, wait), wait):
            return LastPoint(gap, False, True, True, steer_waits=True)
        return LastPoint(gap, False, True, None)
    return LastPoint(gap, False, False, steer_later(ego_advanced(ego, dt), dt))


def with_last_point(
    risk: RiskAssessment,
    threats: Sequence[Target],
    v_ego: float,
    cfg: DecisionConfig,
    a_ego: float,
    point: LastPoint,
) -> RiskAssessment:
    """The risk with the in-lane threats' levels set by the last-point test: critical when
    neither action can wait, else at most a warning."""
    risks = []
    for t in threats:
        r = target_risk(t, v_ego, risk.a_min, risk.a_max, cfg, a_ego)
        if t.motion is not MotionClass.ONCOMING:
            if point.act_now:
                why = (
                    f"{r.reason}; last point: braking from +{cfg.last_point_lookahead:g} s "
                    f"leaves {point.brake_gap:.2f} m, "
                    + ("braking from now avoids" if point.brake_now_avoids else "no evasion then")
                )
                r = replace(r, level=RiskLevel.CRITICAL, reason=why)
            else:
                r = replace(r, level=min(r.level, RiskLevel.WARNING))
        risks.append(r)
    worst = min(risks, key=lambda r: (-r.level, r.target.gap), default=None)
    return replace(risk, worst=worst)
