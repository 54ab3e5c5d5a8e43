"""The controller: tracking -> target selection -> risk -> mode -> (planner) -> motion control.

One `step` per control cycle. The evasive planner, the lateral tracker and the longitudinal
tracker are injected (the Protocols of `controller.types`), so this wiring is tested with fakes
and runs with any implementation. What each mode commands:

- normal, warning: keep the lane (a lane-keeping plan to the lane centre, from where the ego
  is within `lane_return_ay` after a manoeuvre, `controller.lane_return`) and hold the speed;
- brake: ``-a_min``; full brake: ``-a_max`` while that avoids, else the full demand
  (`full_demand`, the brake system's full range, which the ABS turns into the road's limit);
  a stage capped at the friction limit (eq. 4: ``mu g`` at or below it) is the full demand;
  with `full_brake_share` > 0 (the `limit` profile) full braking is the full demand at once;
  pre-crash: the full demand; all keep the lane;
- steer: follow the planner's path, replanned every `replan_period` (the planner's `replan`
  when it has one, which continues the chosen evasion, else `plan`) with the current targets,
  and ``-steer_decel`` capped by the longitudinal share of the friction circle that the plan's
  lateral acceleration leaves at this moment; against a car cutting in (a vehicle moving with
  the ego and closing across the road when the evasion starts) the whole of that share, since
  braking opens the gap as the evasion does (issue 14), and out of braking too (the braking built
  up is kept for the evasion, and is there when a failed evasion falls back on it); every
  replan's predicted clearance to every track is checked (`controller.plan_check`), and to an
  oncoming car every cycle (it closes at both speeds), and an evasion that falls short is given
  up; against an oncoming car (which braking cannot avoid) a failed replan keeps the held path
  while that check holds; with `recheck_every_cycle` the held path is checked against every
  track every cycle and replanned at once when it falls short (a car revealed in the target
  lane); with `evasion_brake_stationary` an evasion begun with every track stopped brakes with
  the full demand down to `evasion_brake_floor` (released a brake delay ahead of it, so that the
  lane change is finished at speed), so that giving it up for a car revealed behind the first
  loses no braking against full braking from its start (issue 14);
- standstill hold: ``-hold_decel``, the steering wheel held where it is;
- driver: no automatic command (steering wheel where the driver has it, no brake, no torque);
  the motion controllers are reset when the system takes over again.

Below `lateral_min_speed` the steering wheel is held instead of tracked (the path-tracking
models are not defined at standstill).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from common.constants import G
from controller.brake_demand import BrakeDemandLog
from controller.decision import (
    DecisionConfig,
    DecisionStateMachine,
    RiskAssessment,
    assess_risk,
)
from controller.lane_return import LaneReturn, lane_keeping_plan, lane_return
from controller.last_point import advanced, last_point, with_last_point
from controller.plan_check import oriented_clearance, plan_clearance
from controller.targets import TargetSelection, TargetSelector, ego_speed_along_road
from controller.tracking import Tracker, TrackingConfig
from controller.types import (
    ActuatorCommand,
    ControllerInput,
    Diagnostics,
    EgoState,
    EvasionPlanner,
    LateralTracker,
    LongitudinalTracker,
    Mode,
    MotionClass,
    ObjectClass,
    Plan,
    PlanResult,
    RoadInfo,
    Target,
)
from controller.vehicle import VehicleConfig

_LANE_KEEPING = (Mode.NORMAL, Mode.WARNING, Mode.BRAKE, Mode.FULL_BRAKE, Mode.PRECRASH)


def _cuts_in(risk: RiskAssessment, y_ego: float, cfg: DecisionConfig) -> bool:
    """Whether the evasion's threat is a vehicle moving with the ego and closing across the road
    (a cut-in): braking during that evasion opens the gap as well."""
    worst = risk.worst
    if worst is None:
        return False
    tg = worst.target
    vehicle = tg.cls in (ObjectClass.CAR, ObjectClass.TRUCK)
    closing = (tg.y - y_ego) * tg.vy < 0.0 and abs(tg.vy) >= cfg.crossing_speed
    return vehicle and tg.vx > cfg.stationary_speed and closing


def _evasion_decel(
    risk: RiskAssessment, y_ego: float, cfg: DecisionConfig, previous: Mode
) -> float:
    """How hard the evasion brakes, within the friction circle's rest: all of it against a cut-in
    (braking opens the gap as the evasion does) and out of braking (releasing the brake would
    throw away the braking built up and in flight, which a failed evasion falls back on), else
    `steer_decel`."""
    braking = previous in (Mode.BRAKE, Mode.FULL_BRAKE, Mode.PRECRASH)
    return math.inf if braking or _cuts_in(risk, y_ego, cfg) else cfg.steer_decel


def _full_braking_evasion(selection: TargetSelection, mu: float, cfg: DecisionConfig) -> bool:
    """Whether an evasion brakes with the full demand from its first cycle
    (`evasion_brake_stationary`): when every tracked object is stopped, braking does not move
    where they are, and a car revealed behind the first in the target lane is then met no faster
    than full braking from the evasion's start would meet the first (issue 14); not on a road
    estimated below `evasion_brake_mu_min`, where the ABS at the limit takes the lateral grip an
    evasion there needs (traffic run 940: mu 0.5, hit at 9.4 m/s where the evasion passed)."""
    targets = selection.targets
    return (
        cfg.evasion_brake_stationary
        and mu >= cfg.evasion_brake_mu_min
        and bool(targets)
        and all(tg.motion is MotionClass.STATIONARY for tg in targets)
    )


def _at_limit(decel: float, mu_g: float, full: float) -> float:
    """A staged deceleration capped at the friction limit (eq. 4) is braking at the limit: the full
    demand, which the ABS holds at what the road gives; a friction estimate too high would
    otherwise build up at the rate of its lower demand, and stop short of what the road gives."""
    return full if decel >= mu_g - 1e-9 else decel


def _check_finite(where: str, **values: float) -> None:
    for name, value in values.items():
        if not math.isfinite(value):
            raise ValueError(f"{where}.{name} must be finite, got {value!r}")


class Controller:
    """The emergency collision-avoidance controller (paper Fig. 1), one `step` per cycle."""

    def __init__(
        self,
        decision: DecisionConfig,
        tracking: TrackingConfig,
        planner: EvasionPlanner,
        lateral: LateralTracker,
        longitudinal: LongitudinalTracker,
        vehicle: VehicleConfig,
    ) -> None:
        self._cfg = decision
        self._planner = planner
        self._lateral = lateral
        self._longitudinal = longitudinal
        self._vehicle = vehicle
        self._tracker = Tracker(tracking, vehicle)
        self._selector = TargetSelector(decision, vehicle)
        self._machine = DecisionStateMachine(decision)
        self._demands = BrakeDemandLog(decision.tau1 + decision.tau2 + 0.1)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first cycle, the injected parts included."""
        self._tracker.reset()
        self._selector.reset()
        self._machine.reset()
        self._demands.reset()
        for part in (self._planner, self._lateral, self._longitudinal):
            part.reset()
        self._t: float | None = None
        self._lane: int | None = None
        self._evasion: Plan | None = None
        self._origin = 0  # the lane an evasion started from
        self._evasion_decel = 0.0  # m/s^2, braking while steering (within the friction circle)
        self._full_evasion = False  # the evasion brakes with the full demand (stopped objects)
        self._threat_id: int | None = None  # the track the evasion started for
        self._plan_t = 0.0
        self._left_plan_end = False
        self._keep: Plan | None = None
        self._keep_lane = (math.nan, math.nan)
        self._back: LaneReturn | None = None

    @property
    def mode(self) -> Mode:
        return self._machine.mode

    def step(self, inp: ControllerInput) -> tuple[ActuatorCommand, Diagnostics]:
        """One control cycle: the actuator command and what was decided and why."""
        ego, road = inp.ego, inp.road
        self._validate(ego, road)
        self._t = ego.t
        tracks = self._tracker.step(ego, inp.objects)
        selection = self._selector.select(tracks, ego)
        v_ego = ego_speed_along_road(ego)
        threats = [th.target for th in selection.threats]
        band = 0.5 * self._vehicle.width + self._cfg.corridor_margin
        risk = assess_risk(
            threats,
            v_ego,
            road.mu_estimate,
            self._cfg,
            max(-ego.ax, 0.0),
            (ego.y, band),
            lambda decel: self._demands.elapsed(ego.t, decel),
            lambda ahead: self._demands.in_flight(ego.t, ahead, self._cfg.tau1, self._cfg.tau2),
            self._vehicle.resistance_decel,
        )
        if self._lane is None:
            self._lane = road.lane_index(ego.y)
        previous = self._machine.mode
        if self._cfg.last_point_lookahead > 0.0 and previous in (Mode.NORMAL, Mode.WARNING):
            risk = self._last_point(risk, threats, ego, v_ego, road, selection, band)
        steer_done = previous is Mode.STEER and self._steer_done(ego)
        extra: dict[str, float] = {}
        replan_failed = threat_gone = False
        failure = "replan failed"
        if previous is Mode.STEER and not steer_done:
            if ego.t - self._plan_t >= self._cfg.replan_period - 1e-9 or self._recheck(
                selection.targets, ego.t
            ):
                feasible = self._replan(ego, selection, road)
                extra["replan_feasible"] = float(feasible)
                replan_failed = not feasible
                if replan_failed and (
                    self._cfg.last_point_lookahead > 0.0 or risk.limit_gap == -math.inf
                ):
                    replan_failed = self._hold_fails(selection, ego.t, extra)
                if feasible and self._evasion is not None:  # the replanned path, checked
                    short = self._short_clearance(self._evasion, selection.targets, ego.t, extra)
                    if short:
                        replan_failed, failure = True, short
            elif self._evasion is not None:  # between replans, against oncoming cars only
                oncoming = tuple(
                    tg for tg in selection.targets if tg.motion is MotionClass.ONCOMING
                )
                short = self._short_clearance(self._evasion, oncoming, ego.t, extra)
                if short:
                    replan_failed, failure = True, short
            threat_gone = self._threat_gone(ego, selection, road)
        decision = self._machine.step(
            ego.t,
            risk,
            inp.driver,
            v_ego,
            steer_done,
            lambda: self._checked_plan(ego, selection.targets, road),
            replan_failed,
            threat_gone,
            failure,
        )
        mode = decision.mode
        if mode is Mode.STEER and decision.plan_result is not None:
            if previous is not Mode.STEER:
                self._origin = self._lane
                self._evasion_decel = _evasion_decel(risk, ego.y, self._cfg, previous)
                self._full_evasion = _full_braking_evasion(selection, road.mu_estimate, self._cfg)
                self._threat_id = risk.worst.target.track_id if risk.worst else None
            self._start_evasion(decision.plan_result, ego.t)
        if mode is not previous:
            if previous in (Mode.STEER, Mode.DRIVER):
                self._evasion = None
                self._lane = road.lane_index(ego.y)
                self._keep = None
            if previous is Mode.DRIVER:
                self._lateral.reset()
                self._longitudinal.reset()
        command, a_target, ax_limit, plan, lateral = self._command(
            mode, decision.standstill_hold, ego, road, risk, v_ego
        )
        self._demands.record(ego.t, command.brake_decel)
        return command, self._diagnostics(
            decision.reason, mode, risk, selection, a_target, ax_limit, plan, lateral, extra
        )

    def _last_point(
        self,
        risk: RiskAssessment,
        threats: list[Target],
        ego: EgoState,
        v_ego: float,
        road: RoadInfo,
        selection: TargetSelection,
        band: float,
    ) -> RiskAssessment:
        """The risk with the in-lane levels of the last-point test (`controller.last_point`)."""
        a_ego = max(-ego.ax, 0.0)

        def steer_later(ego_then: EgoState, dt: float) -> bool:
            later = tuple(advanced(t, v_ego, dt) for t in selection.targets)
            return self._checked_plan(ego_then, later, road).feasible

        lateral = (ego.y, band)
        point = last_point(
            threats,
            ego,
            v_ego,
            road.mu_estimate,
            self._cfg,
            a_ego,
            lateral,
            risk.limit_gap,
            steer_later,
            self._vehicle.resistance_decel,
        )
        return with_last_point(risk, threats, v_ego, self._cfg, a_ego, point)

    def _validate(self, ego: EgoState, road: RoadInfo) -> None:
        _check_finite(
            "ControllerInput.ego",
            t=ego.t,
            x=ego.x,
            y=ego.y,
            yaw=ego.yaw,
            vx=ego.vx,
            vy=ego.vy,
            yaw_rate=ego.yaw_rate,
            ax=ego.ax,
            ay=ego.ay,
            road_wheel_angle=ego.road_wheel_angle,
            steering_wheel_angle=ego.steering_wheel_angle,
        )
        if self._t is not None and ego.t < self._t:
            raise ValueError(f"ControllerInput.ego.t went backwards from {self._t} s to {ego.t} s")
        if not (math.isfinite(road.lane_width) and road.lane_width > 0.0):
            raise ValueError(
                f"ControllerInput.road.lane_width must be > 0 m, got {road.lane_width}"
            )
        if not (math.isfinite(road.mu_estimate) and road.mu_estimate > 0.0):
            raise ValueError(
                f"ControllerInput.road.mu_estimate must be > 0, got {road.mu_estimate}"
            )

    def _start_evasion(self, result: PlanResult, t: float) -> None:
        if result.plan is None:
            raise ValueError(f"planner: a feasible PlanResult without a plan ({result.reason})")
        self._evasion = result.plan
        self._plan_t = t
        self._left_plan_end = False

    def _replan(self, ego: EgoState, selection: TargetSelection, road: RoadInfo) -> bool:
        """Ask the planner again; keep the current path when it finds none."""
        if self._evasion is not None:
            result = self._planner.replan(ego, selection.targets, road, self._evasion)
        else:
            result = self._planner.plan(ego, selection.targets, road)
        self._plan_t = ego.t
        if result.feasible and result.plan is not None:
            self._evasion = result.plan
            return True
        return False

    def _recheck(self, targets: tuple[Target, ...], t: float) -> bool:
        """Whether the held plan is replanned now, between replans (`recheck_every_cycle`): its
        predicted clearance to a track (one revealed in the target lane, or one whose motion
        changed) fell short; the replan re-solves at once for a track new since the plan."""
        if not self._cfg.recheck_every_cycle or self._evasion is None:
            return False
        return bool(self._short_clearance(self._evasion, targets, t, {}))

    def _hold_fails(self, selection: TargetSelection, t: float, extra: dict[str, float]) -> bool:
        """Under the last-point test an evasion is planned at the limit, where a replan may
        fail by a hair, and against an oncoming car braking cannot avoid at all (pre-crash
        braking only mitigates): the held path goes on while its predicted clearance holds."""
        if self._evasion is None:
            return True
        return bool(self._short_clearance(self._evasion, selection.targets, t, extra))

    def _checked_plan(
        self, ego: EgoState, targets: tuple[Target, ...], road: RoadInfo
    ) -> PlanResult:
        """The planner's evasion, refused when its predicted clearance is already too short."""
        result = self._planner.plan(ego, targets, road)
        if result.feasible and result.plan is not None:
            short = self._short_clearance(result.plan, targets, ego.t, {})
            if short:
                return PlanResult(False, f"{result.reason}, but {short}")
        return result

    def _short_clearance(
        self, plan: Plan, targets: tuple[Target, ...], t: float, extra: dict[str, float]
    ) -> str:
        """Why `plan` is predicted to pass an object too closely (empty when it is not):
        below `plan_clearance_min`, or `oncoming_clearance_min` for an oncoming car."""
        cfg = self._cfg
        oncoming = tuple(tg for tg in targets if tg.motion is MotionClass.ONCOMING)
        others = tuple(tg for tg in targets if tg.motion is not MotionClass.ONCOMING)
        check = oriented_clearance if cfg.plan_check_oriented else plan_clearance
        for group, least in (
            (others, cfg.plan_clearance_min),
            (oncoming, cfg.oncoming_clearance_min),
        ):
            clearance = check(plan, group, t, self._vehicle)
            extra["plan_clearance"] = min(extra.get("plan_clearance", math.inf), clearance)
            if clearance < least:
                return f"plan's predicted clearance {clearance:.2f} m < {least:g} m"
        return ""

    def _threat_gone(self, ego: EgoState, selection: TargetSelection, road: RoadInfo) -> bool:
        """No threat on the ego's path nor on its original lane, and the evasion's own threat
        went away before the ego had passed it (once passed, the lane change runs to its end)."""
        if selection.threats or self._origin_threatened(ego, selection, road):
            return False
        own = [t for t in selection.targets if t.track_id == self._threat_id]
        return not own or own[0].gap > -self._vehicle.length

    def _origin_threatened(self, ego: EgoState, selection: TargetSelection, road: RoadInfo) -> bool:
        """Whether a target would threaten the ego back on the lane its evasion started from."""
        y = self._origin * road.lane_width
        back = replace(ego, y=y, yaw=0.0, vy=0.0, vx=ego_speed_along_road(ego))
        return self._selector.in_path(selection.targets, back)

    def _steer_done(self, ego: EgoState) -> bool:
        """The lane change is over: the plan has run out, or the ego has settled at its end."""
        plan = self._evasion
        if plan is None:
            return True
        cfg = self._cfg
        off_y = abs(ego.y - float(plan.y[-1]))
        off_yaw = abs(math.remainder(ego.yaw - float(plan.heading[-1]), 2.0 * math.pi))
        if off_y > cfg.lane_change_tol_y:
            self._left_plan_end = True
        settled = (
            self._left_plan_end
            and off_y <= cfg.lane_change_tol_y
            and off_yaw <= cfg.lane_change_tol_yaw
        )
        return settled or ego.t - self._plan_t >= float(plan.t[-1] - plan.t[0])

    def _lane_keeping(self, ego: EgoState, lane_centre: float, lane_width: float) -> Plan:
        """The lane-keeping plan, made anew when the lane changes, after steering or driver
        control, or when the ego has passed its middle (in time or along x). A new lane (and
        the first plan) starts a return from where the ego is to the lane centre; a renewed plan
        goes on along the same one. In between it is the same path, and reusing it spares the
        lateral tracker a new path frame every cycle."""
        plan = self._keep
        same_lane = self._keep_lane == (lane_centre, lane_width)
        if plan is not None and same_lane:
            mid = plan.t.size // 2
            if ego.t < plan.t[mid] and ego.x < plan.x[mid]:
                return plan
        if plan is None or not same_lane or self._back is None:
            self._back = lane_return(ego, lane_centre, self._cfg)
        self._keep = lane_keeping_plan(ego, lane_centre, lane_width, self._cfg, self._back)
        self._keep_lane = (lane_centre, lane_width)
        return self._keep

    def _command(
        self,
        mode: Mode,
        hold: bool,
        ego: EgoState,
        road: RoadInfo,
        risk: RiskAssessment,
        v_ego: float,
    ) -> tuple[ActuatorCommand, float, float, Plan | None, tuple[float, float]]:
        """(command, a_target, ax_limit, plan followed, (lateral error, heading error))."""
        cfg = self._cfg
        mu_g = road.mu_estimate * G
        if mode is Mode.DRIVER:
            return ActuatorCommand(ego.steering_wheel_angle, 0.0, 0.0), 0.0, mu_g, None, (0.0, 0.0)
        if mode is Mode.STEER and self._evasion is not None:
            plan = self._evasion
            ay_now = float(np.interp(ego.t, plan.t, np.abs(plan.ay)))
            ax_limit = math.sqrt(max(mu_g**2 - ay_now**2, 0.0))
            planned = 0.0 if plan.ax is None else -float(np.interp(ego.t, plan.t, plan.ax))
            a_target = -min(max(self._evasion_decel, planned), ax_limit)
            if self._full_evasion:  # the speed a brake delay from now, at the present decel
                ahead = v_ego - max(-ego.ax, 0.0) * (cfg.tau1 + 0.5 * cfg.tau2)
                self._full_evasion = ahead > cfg.evasion_brake_floor  # down to the floor, once
            if self._full_evasion:  # the full demand: the ABS holds the road's limit
                a_target, ax_limit = -cfg.full_demand, cfg.full_demand
        else:
            lane_centre = self._lane * road.lane_width
            plan = self._lane_keeping(ego, lane_centre, road.lane_width)
            ax_limit = mu_g
            full = cfg.full_demand
            a_max = risk.a_max if risk.a_max_holds() else full
            if cfg.full_brake_share > 0.0:  # full braking is the full demand (`full_braking`)
                a_max = full
            decel = {Mode.BRAKE: risk.a_min, Mode.FULL_BRAKE: a_max, Mode.PRECRASH: full}
            decel = {m: _at_limit(a, mu_g, full) for m, a in decel.items()}
            a_target = -decel.get(mode, 0.0)
            if -a_target > ax_limit:  # the full demand: the ABS holds the road's limit
                ax_limit = -a_target
        if hold:
            a_target = -cfg.hold_decel
        errors = (0.0, 0.0)
        steering = ego.steering_wheel_angle
        if v_ego >= cfg.lateral_min_speed and not hold:
            out = self._lateral.step(ego, plan, road.mu_estimate)
            _check_finite("lateral tracker output", steering_wheel_angle=out.steering_wheel_angle)
            steering = out.steering_wheel_angle
            errors = (out.lateral_error, out.heading_error)
        brake, torque = self._longitudinal.step(ego, a_target, ax_limit)
        _check_finite("longitudinal tracker output", brake_decel=brake, drive_torque=torque)
        if brake < 0.0:
            raise ValueError(f"longitudinal tracker returned a negative brake demand {brake}")
        if not hold and -a_target >= cfg.full_demand:
            brake, torque = cfg.full_demand, 0.0  # the full demand, no PI trimming
        return ActuatorCommand(steering, brake, torque), a_target, ax_limit, plan, errors

    def _diagnostics(
        self,
        reason: str,
        mode: Mode,
        risk: RiskAssessment,
        selection: TargetSelection,
        a_target: float,
        ax_limit: float,
        plan: Plan | None,
        lateral: tuple[float, float],
        extra: dict[str, float],
    ) -> Diagnostics:
        extra.update(
            a_min=risk.a_min,
            a_max=risk.a_max,
            brake_gap=risk.brake_gap,
            limit_gap=risk.limit_gap,
            ax_limit=ax_limit,
            level=float(risk.level),
            release_level=float(risk.release_level),
            n_tracks=float(len(selection.targets)),
            n_threats=float(len(selection.threats)),
            standstill_hold=float(self._machine.holding),
            lane_index=float(self._lane),
        )
        worst = risk.worst
        if worst is None:
            return Diagnostics(
                mode=mode,
                reason=reason,
                a_target=a_target,
                lateral_error=lateral[0],
                heading_error=lateral[1],
                plan=plan,
                extra=extra,
            )
        for threat in selection.threats:
            if threat.target.track_id == worst.target.track_id and math.isfinite(
                threat.time_to_conflict
            ):
                extra["time_to_conflict"] = threat.time_to_conflict
        d = worst.distances
        return Diagnostics(
            mode=mode,
            reason=reason,
            target_id=worst.target.track_id,
            gap=worst.target.gap,
            L_w=d.L_w if d is not None else None,
            L_b=d.L_b if d is not None else None,
            L_s=d.L_s if d is not None else None,
            ttc_inv=worst.ttc_inv,
            a_target=a_target,
            lateral_error=lateral[0],
            heading_error=lateral[1],
            plan=plan,
            extra=extra,
        )
