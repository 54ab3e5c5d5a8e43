"""The multi-level decision (paper section 2.2, Fig. 6): risk levels and the mode state machine.

Risk of each threat, recomputed every cycle from the current speeds:

- obstacles in the ego lane moving with it, stationary, braking or crossing, by the gap ``L``
  against the safety distances: ``L > L_w`` none, ``L_b < L <= L_w`` warning,
  ``L_s < L <= L_b`` braking, ``L <= L_s`` critical;
- oncoming obstacles by ``TTC^-1`` (eq. 5): above ``ttc_inv_warning`` warning, at or above
  ``ttc_inv_steer`` critical.

Modes: normal and warning drive on; braking risk brakes at ``a_min``; critical risk found while
braking brakes at ``a_max``. Critical risk found while not braking brakes at ``a_max`` when that
avoids every threat (`RiskAssessment.brake_gap`, the physical prediction of
`controller.brake_outcome`, leaves `brake_margin`), else asks the planner for an evasive path
and steers along it, or brakes with the full demand (pre-crash) when there is none.

Every mode re-assesses every cycle (issue 14): braking at ``a_min`` that would not avoid even at
``a_max`` goes to full braking at once; full braking that would not avoid even at the friction
limit asks for an evasion, else pre-crash; a steering manoeuvre given up (its replan failed, or
its replanned path's predicted clearance to an object fell short, checked by the controller)
brakes when braking at ``a_max`` or at the friction limit avoids, else takes a fresh evasion
(either side) or pre-crash braking; an evasion that would have to outrun a crossing road
user (steer the way it walks) is not taken while braking at the friction limit avoids (full
braking instead); a manoeuvre whose
threat is gone (no threat on the ego's path nor on its original lane for `threat_gone_time`)
ends.
Braking and steering start at once. De-escalation needs the risk to stay below the mode's level
for `hold_time`, measured with thresholds widened by the hysteresis, and a warning waits until
normal driving has lasted `hold_time`, so a noisy target cannot make the mode chatter. Braking
at ``a_min`` goes on to standstill unless the threat itself goes away (it leaves the corridor or
the ego no longer closes on it); full and pre-crash braking always go on to standstill, and a
car braked to a stop is held there until the driver takes over. A finished
lane change returns to normal driving. A driver input beyond its threshold hands control back in
any mode, and the system stays out until the driver has let go and the risk has cleared.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace
from enum import IntEnum

import numpy as np

from controller.brake_outcome import braking_min_gap
from controller.safety_distance import (
    BrakeTiming,
    G,
    SafetyDistances,
    decel_limits,
    safety_distances,
    ttc_inverse,
)
from controller.types import DriverInput, Mode, MotionClass, PlanResult, Target

# the boolean keys of DecisionConfig (every other key is a number)
SWITCHES = frozenset({"plan_check_oriented", "recheck_every_cycle", "evasion_brake_stationary"})


@dataclass(frozen=True)
class DecisionConfig:
    """Safety distances, target selection and mode logic. Defaults are the `paper` profile."""

    # safety distances (paper section 2.1)
    a_min: float = 4.0  # m/s^2, emergency braking deceleration before the friction cap (eq. 4)
    a_max: float = 7.0  # m/s^2, full braking deceleration before the friction cap (eq. 4)
    tau1: float = 0.35  # s, brake dead time assumed (eq. 1); the plant has its own
    tau2: float = 0.3  # s, brake build-up time assumed (eq. 1); the plant has its own
    t_driver: float = 1.2  # s, driver reaction to a warning (L_w); surveys give 1.0-1.5 s
    ttc_inv_warning: float = 0.3  # 1/s, oncoming: warning above this (eq. 5)
    ttc_inv_steer: float = 0.5  # 1/s, oncoming: emergency steering at or above this
    # target selection
    horizon: float = 5.0  # s, prediction horizon of the corridor check
    horizon_step: float = 0.05  # s, sampling of that prediction
    corridor_margin: float = 0.3  # m, added to each side of the ego's half width
    conflict_time_margin: float = 0.5  # s, lateral positions swept either side of a meeting
    closing_speed_min: float = 0.5  # m/s, an in-lane target is a threat when closing faster
    accel_horizon: float = 1.0  # s, how long a non-braking acceleration is extrapolated
    stationary_speed: float = 0.5  # m/s, slower along the road is stationary
    oncoming_speed: float = 1.0  # m/s, faster against the ego is oncoming
    crossing_speed: float = 0.5  # m/s, lateral speed (dominating) that makes a crossing target
    emergency_decel: float = 2.0  # m/s^2, deceleration estimate that makes emergency braking
    emergency_decel_exit: float = 1.0  # m/s^2, emergency braking ends below this deceleration
    emergency_accel_sigma: float = 1.5  # m/s^2, largest 1-sigma acceleration error to enter it
    emergency_confirm_time: float = 0.05  # s, the deceleration must last this long to enter it
    # mode machine
    hold_time: float = 0.5  # s, a lower risk must last this long before a mode de-escalates
    hysteresis_distance: float = 1.0  # m, release only with the gap this much beyond a threshold
    hysteresis_ttc_inv: float = 0.05  # 1/s, release only with TTC^-1 this much below a threshold
    override_steer_torque: float = 3.0  # N m, driver steering torque that overrides
    override_brake_pedal: float = 0.1  # 0..1, driver brake pedal that overrides
    override_accel_pedal: float = 0.1  # 0..1, driver accelerator pedal that overrides
    standstill_speed: float = 0.1  # m/s, below this a braked car is held
    hold_decel: float = 3.0  # m/s^2, brake demand that holds the car at standstill
    # steering and lane keeping
    replan_period: float = 0.1  # s, the planner is asked again this often while steering
    steer_decel: float = 0.0  # m/s^2, braking while steering (within the friction share left)
    lane_change_tol_y: float = 0.2  # m, lane change done within this of the plan's end
    lane_change_tol_yaw: float = 0.02  # rad, and with the heading this close to the plan's end
    lane_keep_horizon: float = 3.0  # s, length of the lane-keeping reference
    lane_keep_step: float = 0.05  # s, its sampling
    lane_return_ay: float = 0.5  # m/s^2, peak lateral acceleration back to the lane centre
    lateral_min_speed: float = 1.0  # m/s, below this the steering wheel is held, not tracked
    # brake or steer by outcome (issue 14)
    brake_margin: float = 1.0  # m, predicted gap left by braking at a_max that counts as avoiding
    threat_gone_time: float = 0.2  # s, no threat left this long ends a steering manoeuvre
    plan_clearance_min: float = 0.0  # m, a plan predicted to pass any object closer is given up
    oncoming_clearance_min: float = 0.15  # m, the same for an oncoming car (its drift may go on)
    plan_check_oriented: bool = False  # the plan check's boxes turned as they are, not bounded
    # along the road's axes (`controller.plan_check.oriented_clearance`; the `limit` profile)
    recheck_every_cycle: bool = False  # the held plan's predicted clearance to every track is
    # checked every cycle, not only at replans (oncoming cars only): a car revealed in the target
    # lane is replanned for, and the evasion given up, in the cycle it is tracked (issue 14)
    evasion_brake_stationary: bool = False  # an evasion begun with every track stopped brakes
    # with the full demand from its first cycle (the ABS holds the road's limit; followed slower,
    # the path passes a stopped car no closer, and a car revealed behind it is met no faster than
    # full braking from the evasion's start would meet the first; issue 14)
    evasion_brake_floor: float = 10.0  # m/s, that braking ends a brake delay (tau1 + tau2 / 2)
    # before this speed, so that the evasion is finished at speed (the planner's brake_min_speed)
    evasion_brake_mu_min: float = 0.7  # that braking only on a road estimated at least this
    # grippy: lower, the ABS at the limit takes the lateral grip the evasion needs
    full_demand: float = 15.0  # m/s^2, pre-crash brake demand: the brake system's full range,
    # which the ABS turns into the road's limit
    last_point_lookahead: float = 0.0  # s, > 0: act at the last point to brake or steer, tested
    # this far ahead every cycle (`controller.last_point`, the `limit` profile); 0: the distances
    brake_preference: float = 0.0  # s, > 0 (with the look-ahead): at the last point to brake,
    # brake only when no evasion is found this much later (the last point of the best action,
    # braking while it comes no more than this before steering's); 0: braking wherever it avoids
    brake_first_speed: float = 0.0  # m/s, up to this ego speed braking wherever it avoids, all
    # the same (UN R152's range asks an AEBS to brake; the `limit` profile); above it, as above
    lead_brake_share: float = 1.0  # a moving threat is taken able to brake at this share of the
    # estimated mu g from now: full braking stays at a_max, and staged braking at a_min, only
    # while a_max would avoid that too (`RiskAssessment.reserve_gap`, run 545); 0: not checked
    full_brake_share: float = 0.0  # > 0: full braking commands `full_demand` and is predicted
    # at this share of mu g (what the ABS holds, identified on the plant), built up at the full
    # demand's rate (`full_braking`, the `limit` profile); 0: at a_max over the whole build-up

    def __post_init__(self) -> None:
        nonnegative = {
            "tau1",
            "tau2",
            "t_driver",
            "conflict_time_margin",
            "emergency_confirm_time",
            "closing_speed_min",
            "accel_horizon",
            "hold_time",
            "hysteresis_distance",
            "hysteresis_ttc_inv",
            "steer_decel",
            "lateral_min_speed",
            "plan_clearance_min",
            "oncoming_clearance_min",
            "last_point_lookahead",
            "full_brake_share",
            "brake_preference",
            "brake_first_speed",
            "lead_brake_share",
        }
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in SWITCHES:
                if not isinstance(value, bool):
                    raise ValueError(
                        f"DecisionConfig.{f.name} must be true or false, got {value!r}"
                    )
                continue
            if isinstance(value, bool) or not isinstance(value, float | int):
                raise ValueError(f"DecisionConfig.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"DecisionConfig.{f.name} must be finite, got {value!r}")
            if f.name in nonnegative:
                if value < 0.0:
                    raise ValueError(f"DecisionConfig.{f.name} must be >= 0, got {value!r}")
            elif value <= 0.0:
                raise ValueError(f"DecisionConfig.{f.name} must be > 0, got {value!r}")
        if self.full_brake_share > 1.0:
            raise ValueError(
                f"DecisionConfig.full_brake_share must be <= 1, got {self.full_brake_share!r}"
            )
        if self.a_min > self.a_max:
            raise ValueError(f"DecisionConfig: a_min ({self.a_min}) exceeds a_max ({self.a_max})")
        if self.ttc_inv_warning >= self.ttc_inv_steer:
            raise ValueError(
                f"DecisionConfig: ttc_inv_warning ({self.ttc_inv_warning}) must be below "
                f"ttc_inv_steer ({self.ttc_inv_steer})"
            )
        if self.emergency_decel_exit > self.emergency_decel:
            raise ValueError(
                f"DecisionConfig: emergency_decel_exit ({self.emergency_decel_exit}) exceeds "
                f"emergency_decel ({self.emergency_decel})"
            )
        if self.horizon_step > self.horizon or self.lane_keep_step > self.lane_keep_horizon:
            raise ValueError("DecisionConfig: a sampling step exceeds its horizon")

    @property
    def timing(self) -> BrakeTiming:
        return BrakeTiming(tau1=self.tau1, tau2=self.tau2, t_driver=self.t_driver)


class RiskLevel(IntEnum):
    NONE = 0
    WARNING = 1
    BRAKE = 2
    CRITICAL = 3


@dataclass(frozen=True)
class TargetRisk:
    """The risk one threat poses this cycle."""

    target: Target
    level: RiskLevel  # with the nominal thresholds
    release_level: RiskLevel  # with the thresholds widened by the hysteresis
    distances: SafetyDistances | None  # None for an oncoming target
    ttc_inv: float
    reason: str


@dataclass(frozen=True)
class RiskAssessment:
    """The worst risk over all threats, and the friction-limited decelerations used."""

    worst: TargetRisk | None
    release_level: RiskLevel  # worst over all threats, hysteresis applied
    a_min: float
    a_max: float
    brake_gap: float = math.inf  # m, smallest gap left over all threats braking at a_max now
    # (with `full_brake_share` > 0: at the full demand, as `limit_gap`)
    limit_gap: float = math.inf  # m, the same braking at the friction limit mu g
    reserve_gap: float = math.inf  # m, as brake_gap with each moving threat braking at
    # `lead_brake_share` x mu g from now (the worst a lead can do on this road)

    def braking_avoids(self, margin: float) -> bool:
        """Braking at a_max from now leaves at least `margin` to every threat."""
        return self.brake_gap >= margin

    def a_max_holds(self) -> bool:
        """Braking at a_max avoids every threat as estimated and keeps its reserve against a
        moving one braking at the friction limit from now (else the full demand)."""
        return self.brake_gap >= 0.0 and self.reserve_gap >= 0.0

    @property
    def level(self) -> RiskLevel:
        return self.worst.level if self.worst is not None else RiskLevel.NONE


def _gap_level(gap: float, d: SafetyDistances) -> RiskLevel:
    if gap <= d.L_s:
        return RiskLevel.CRITICAL
    if gap <= d.L_b:
        return RiskLevel.BRAKE
    if gap <= d.L_w:
        return RiskLevel.WARNING
    return RiskLevel.NONE


def _ttc_level(ttc_inv: float, cfg: DecisionConfig) -> RiskLevel:
    if ttc_inv >= cfg.ttc_inv_steer:
        return RiskLevel.CRITICAL
    if ttc_inv > cfg.ttc_inv_warning:
        return RiskLevel.WARNING
    return RiskLevel.NONE


def target_risk(
    target: Target,
    v_ego: float,
    a_min: float,
    a_max: float,
    cfg: DecisionConfig,
    a_ego: float = 0.0,
) -> TargetRisk:
    """Risk level of one threat by its motion class (Table 1 distances or eq. 5).

    ``a_ego`` is the ego's current deceleration (>= 0), which shortens the safety distances
    once the brake acts (`controller.safety_distance.safety_distances`).
    """
    v_ego = max(v_ego, 0.0)
    ttc_inv = ttc_inverse(v_ego, target.vx, target.gap)
    if target.motion is MotionClass.ONCOMING:
        level = _ttc_level(ttc_inv, cfg)
        release = _ttc_level(ttc_inv + cfg.hysteresis_ttc_inv, cfg)
        reason = (
            f"oncoming target {target.track_id}: TTC^-1 {ttc_inv:.3f} 1/s "
            f"(warning > {cfg.ttc_inv_warning}, steer >= {cfg.ttc_inv_steer})"
        )
        return TargetRisk(target, level, release, None, ttc_inv, reason)
    d = safety_distances(
        target.motion, v_ego, target.vx, target.ax, a_min, a_max, cfg.timing, max(a_ego, 0.0)
    )
    level = _gap_level(target.gap, d)
    release = _gap_level(target.gap - cfg.hysteresis_distance, d)
    reason = (
        f"{target.motion.value} target {target.track_id}: L {target.gap:.1f} m "
        f"(L_w {d.L_w:.1f}, L_b {d.L_b:.1f}, L_s {d.L_s:.1f} m)"
    )
    return TargetRisk(target, level, release, d, ttc_inv, reason)


def full_braking(mu: float, cfg: DecisionConfig) -> tuple[float, BrakeTiming]:
    """The deceleration and brake timing that full braking at the friction limit is predicted
    with: with `full_brake_share` > 0 the full demand, which the ABS holds at that share of
    mu g and which reaches it in that part of the build-up (the brake ramps the demand, not the
    road's limit, over tau2); else mu g over the whole build-up."""
    if cfg.full_brake_share <= 0.0:
        return mu * G, cfg.timing
    decel = cfg.full_brake_share * mu * G
    ramp = min(decel / cfg.full_demand, 1.0)
    return decel, replace(cfg.timing, tau2=cfg.tau2 * ramp)


def assess_risk(
    threats: Sequence[Target],
    v_ego: float,
    mu: float,
    cfg: DecisionConfig,
    a_ego: float = 0.0,
    lateral: tuple[float, float] | None = None,
    elapsed: Callable[[float], float] | None = None,
    pending: Callable[[np.ndarray], np.ndarray] | None = None,
    resistance: tuple[float, float] | None = None,
) -> RiskAssessment:
    """The worst threat (highest level, then smallest gap) with friction-limited decelerations
    and what braking from now would leave (`lateral`: the ego's y and band half width, see
    `controller.brake_outcome.braking_min_gap`; `elapsed(decel)`: how long ago a demand of
    `decel` was commanded, `controller.brake_demand`, none when not given; `pending(t)`: the
    brake level the demands already commanded give t s from now, none when not given;
    `resistance`: the car's drag and rolling resistance, counted with `full_brake_share` > 0)."""
    a_min, a_max = decel_limits(mu, cfg.a_min, cfg.a_max)
    risks = [target_risk(t, v_ego, a_min, a_max, cfg, a_ego) for t in threats]
    worst = min(risks, key=lambda r: (-r.level, r.target.gap), default=None)
    release = max((r.release_level for r in risks), default=RiskLevel.NONE)
    v, a0 = max(v_ego, 0.0), max(a_ego, 0.0)

    def gap(
        decel: float,
        timing: BrakeTiming,
        resist: tuple[float, float] | None,
        targets: Sequence[Target] = threats,
    ) -> float:
        if elapsed is not None:
            timing = replace(timing, elapsed=elapsed(decel))
        return min(
            (
                braking_min_gap(
                    t, v, a0, decel, timing, lateral, pending=pending, resistance=resist
                )
                for t in targets
            ),
            default=math.inf,
        )

    leads = [_braking_at_limit(t, cfg.lead_brake_share * mu * G) for t in threats]
    leads = [t for t in leads if t is not None] if cfg.lead_brake_share > 0.0 else []
    if cfg.full_brake_share > 0.0:  # full braking is the full demand (`full_braking`)
        brake_gap = limit_gap = gap(*full_braking(mu, cfg), resistance)
        reserve_gap = gap(*full_braking(mu, cfg), resistance, leads)
    else:
        brake_gap = gap(a_max, cfg.timing, None)
        limit_gap = gap(*full_braking(mu, cfg), None)
        reserve_gap = gap(a_max, cfg.timing, None, leads)
    return RiskAssessment(
        worst=worst,
        release_level=release,
        a_min=a_min,
        a_max=a_max,
        brake_gap=brake_gap,
        limit_gap=limit_gap,
        reserve_gap=reserve_gap,
    )


def _braking_at_limit(target: Target, decel: float) -> Target | None:
    """A threat moving along the road taken braking at least at `decel` (m/s^2) from now, as
    certain (run 545: under sensor latency the onset of a lead's hard braking shows a few
    cycles late and its young estimate far below the truth); None for one that cannot brake."""
    if target.motion not in (MotionClass.SAME_DIRECTION, MotionClass.EMERGENCY_BRAKING):
        return None
    return replace(target, ax=min(target.ax - target.ax_sigma, -decel), ax_sigma=0.0)


def _outruns_crossing(risk: RiskAssessment, result: PlanResult) -> bool:
    """Whether the evasion steers the way the crossing threat walks: it must pass ahead of it,
    and fails as soon as the road user walks on faster than its young estimate (issue 14)."""
    worst, plan = risk.worst, result.plan
    if worst is None or plan is None or worst.target.motion is not MotionClass.CROSSING:
        return False
    return plan.side * worst.target.vy > 0.0


def driver_override(driver: DriverInput, cfg: DecisionConfig) -> str | None:
    """Why the driver overrides (the input beyond its threshold), or None."""
    if abs(driver.steer_torque) > cfg.override_steer_torque:
        return f"driver steering torque {driver.steer_torque:.1f} N m"
    if driver.brake_pedal > cfg.override_brake_pedal:
        return f"driver brake pedal {driver.brake_pedal:.2f}"
    if driver.accel_pedal > cfg.override_accel_pedal:
        return f"driver accelerator pedal {driver.accel_pedal:.2f}"
    return None


@dataclass(frozen=True)
class ModeDecision:
    mode: Mode
    reason: str
    standstill_hold: bool  # the car is held at standstill by the brake
    plan_result: PlanResult | None  # the planner's answer when it was asked this cycle


_BRAKING = (Mode.BRAKE, Mode.FULL_BRAKE, Mode.PRECRASH)


class DecisionStateMachine:
    """Mode transitions of Fig. 6 with hold time, hysteresis, standstill hold and override."""

    def __init__(self, config: DecisionConfig) -> None:
        self._cfg = config
        self.reset()

    def reset(self) -> None:
        self._mode = Mode.NORMAL
        self._since = -math.inf  # time the current mode was entered
        self._release_since: float | None = None
        self._gone_since: float | None = None  # since when no threat is left while steering
        self._hold = False

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def holding(self) -> bool:
        """Whether the car is held at standstill."""
        return self._hold

    def step(
        self,
        t: float,
        risk: RiskAssessment,
        driver: DriverInput,
        v_ego: float,
        steer_done: bool,
        request_plan: Callable[[], PlanResult],
        replan_failed: bool = False,
        threat_gone: bool = False,
        failure: str = "replan failed",
    ) -> ModeDecision:
        """The mode for this cycle; ``request_plan`` is called only when steering is needed.

        While steering, `replan_failed` says the evasion is given up this cycle (`failure` says
        why: the replan found no path, or the plan's predicted clearance to an object fell below
        `plan_clearance_min`) and `threat_gone` that no threat is left on the ego's path nor on
        its original lane.
        """
        override = driver_override(driver, self._cfg)
        if override is not None and self._mode is not Mode.DRIVER:
            return self._enter(t, Mode.DRIVER, f"{override}: control handed back")
        mode = self._mode
        if mode is Mode.DRIVER:
            if override is None and self._released(t, risk.release_level is RiskLevel.NONE):
                return self._enter(t, Mode.NORMAL, "driver let go and risk cleared")
            return self._stay(override or "waiting for the risk to clear")
        if mode is Mode.STEER:
            return self._steering(
                t, risk, steer_done, request_plan, replan_failed, threat_gone, failure
            )
        if mode in _BRAKING:
            return self._braking(t, risk, v_ego, request_plan)
        return self._driving(t, risk, request_plan)

    def _steering(
        self,
        t: float,
        risk: RiskAssessment,
        steer_done: bool,
        request_plan: Callable[[], PlanResult],
        replan_failed: bool,
        threat_gone: bool,
        why: str,
    ) -> ModeDecision:
        if steer_done:
            return self._enter(t, Mode.NORMAL, "lane change complete")
        if not threat_gone:
            self._gone_since = None
        elif self._gone_since is None:
            self._gone_since = t
        if self._gone_since is not None and t - self._gone_since >= self._cfg.threat_gone_time:
            return self._enter(t, Mode.NORMAL, "threat gone: manoeuvre ended")
        if not replan_failed:
            return self._stay("following the evasive path")
        if risk.braking_avoids(self._cfg.brake_margin):
            return self._enter(t, Mode.FULL_BRAKE, f"{why}: braking at a_max avoids")
        if risk.limit_gap >= self._cfg.brake_margin:
            return self._enter(t, Mode.FULL_BRAKE, f"{why}: braking at the friction limit avoids")
        return self._evade(t, risk, request_plan, why)

    def _evade(
        self, t: float, risk: RiskAssessment, request_plan: Callable[[], PlanResult], why: str
    ) -> ModeDecision:
        """Steer along a fresh evasive path (either side), else pre-crash braking; full braking
        instead of a path that must outrun a crossing road user while braking at the friction
        limit avoids."""
        result = request_plan()
        if result.feasible and _outruns_crossing(risk, result) and risk.limit_gap >= 0.0:
            why = f"{why}: braking at mu g avoids, the evasion would outrun a crossing"
            return self._enter(t, Mode.FULL_BRAKE, why, result)
        if result.feasible:
            return self._enter(t, Mode.STEER, f"{why}: evasive path", result)
        return self._enter(t, Mode.PRECRASH, f"{why}: no evasive path ({result.reason})", result)

    def _braking(
        self,
        t: float,
        risk: RiskAssessment,
        v_ego: float,
        request_plan: Callable[[], PlanResult],
    ) -> ModeDecision:
        if self._hold or v_ego < self._cfg.standstill_speed:
            self._hold = True
            return self._stay("standstill hold until the driver takes over")
        if self._mode is Mode.BRAKE:
            if self._released(t, risk.worst is None):
                return self._enter(t, Mode.NORMAL, "no threat left")
            if risk.level is RiskLevel.CRITICAL:
                why = f"{risk.worst.reason}: L <= L_s while braking"
                return self._enter(t, Mode.FULL_BRAKE, why)
            if not risk.braking_avoids(0.0):
                return self._enter(t, Mode.FULL_BRAKE, "braking at a_min would not avoid")
            if risk.reserve_gap < 0.0:
                why = "braking at a_max would not avoid a lead braking at the friction limit"
                return self._enter(t, Mode.FULL_BRAKE, why)
        elif self._mode is Mode.FULL_BRAKE and risk.limit_gap < 0.0:
            return self._evade(t, risk, request_plan, "braking at the friction limit collides")
        if risk.worst is None:
            return self._stay("threat gone, braking on to standstill")
        return self._stay(risk.worst.reason)

    def _driving(
        self, t: float, risk: RiskAssessment, request_plan: Callable[[], PlanResult]
    ) -> ModeDecision:
        level = risk.level
        if level is RiskLevel.CRITICAL:
            if risk.braking_avoids(self._cfg.brake_margin):
                why = f"{risk.worst.reason}: braking at a_max avoids"
                return self._enter(t, Mode.FULL_BRAKE, why)
            return self._evade(t, risk, request_plan, risk.worst.reason)
        if level is RiskLevel.BRAKE:
            return self._enter(t, Mode.BRAKE, f"{risk.worst.reason}: L <= L_b")
        if level is RiskLevel.WARNING:
            return self._warn(t, risk.worst.reason)
        if self._mode is Mode.WARNING:
            if self._released(t, risk.release_level is RiskLevel.NONE):
                return self._enter(t, Mode.NORMAL, "risk cleared")
            return self._stay("warning held")
        return self._stay("no threat" if risk.worst is None else risk.worst.reason)

    def _warn(self, t: float, reason: str) -> ModeDecision:
        """Warn, unless normal driving has just resumed (a warning alone waits the hold time)."""
        self._release_since = None
        if self._mode is Mode.WARNING:
            return self._stay(reason)
        if t - self._since < self._cfg.hold_time:
            return self._stay(f"{reason}: warning held back, normal driving resumed < hold time")
        return self._enter(t, Mode.WARNING, reason)

    def _released(self, t: float, clear: bool) -> bool:
        """Whether the release condition has held for the hold time, in a mode that has too."""
        if not clear:
            self._release_since = None
            return False
        if self._release_since is None:
            self._release_since = t
        return t - self._release_since >= self._cfg.hold_time and t - self._since >= (
            self._cfg.hold_time
        )

    def _enter(
        self, t: float, mode: Mode, reason: str, result: PlanResult | None = None
    ) -> ModeDecision:
        self._mode = mode
        self._since = t
        self._release_since = None
        self._gone_since = None
        self._hold = False
        return ModeDecision(mode=mode, reason=reason, standstill_hold=False, plan_result=result)

    def _stay(self, reason: str) -> ModeDecision:
        return ModeDecision(
            mode=self._mode, reason=reason, standstill_hold=self._hold, plan_result=None
        )
