"""The evasive path planner (paper section 3): hazard windows -> drivable area -> lateral QP.

`EvasionPlannerQP.plan` plans from scratch: for each side (left, right) it tries a lane change
into the neighbouring lane (if the road has one) and an evasion within the ego's lane that
returns to its centre, builds each drivable area (`controller.corridor`), drops those that are
closed, solves the rest (`controller.path_qp`) and keeps the cheapest feasible path. A closed
area or an infeasible QP is "no path", with the reason; the decision layer then brakes.

An evasion within the lane is how the paper's oncoming case (Table 3, Figs. 20-21) is read
here: the oncoming car reaches 1 m across the centre line into the ego lane (its near edge at
y = 0.75 m for 3.5 m lanes), it occupies its own lane so a lane change to the left is not free,
the road has no lane to the right, and the ego moves right within its lane until the car has
passed, then back to the lane centre (the paper's "merging" phase).

`EvasionPlannerQP.replan` re-solves the chosen evasion at a fixed rate (`replan_period`) from
the previous plan's state at the current time (continuity: no jump in y, v_y, a_y), or from the
measured state when the ego has drifted more than `replan_reset` from it, warm-started from
the previous solution.

The QP plans the reference point A (rear-axle midpoint, paper Fig. 8) at the ego's current
speed along the road, as a kinematic vehicle whose yaw is the direction of A's velocity. The
Plan handed to tracking describes the centre of gravity (A + lr along the heading): its x, y,
v_y, a_y, the heading (yaw), curvature (yaw rate / speed), and the corridor bounds as they
apply to the CG along this path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from common.constants import G
from controller.corridor import Corridor, Strip, build_corridor, road_edges
from controller.evasion_speed import EvasionSpeed, braking_speed
from controller.hazard import (
    EgoFootprint,
    HazardWindow,
    ObstacleMotion,
    braking_hazard_window,
    hazard_window,
)
from controller.path_qp import (
    BOUND_TOLERANCE,
    N_STATES,
    LateralPathQP,
    QPSolution,
    SoftLateralPathQP,
    lane_change_profile,
    lane_change_shape,
    reach_bound,
)
from controller.types import EgoState, MotionClass, Plan, PlanResult, RoadInfo, Target
from controller.vehicle import VehicleConfig

# With `footprint_heading`: the heading floors tried in turn, as shares of the heading of the
# fastest lateral move the limits allow (0: none; a floor asks the path for that lateral speed
# while the ego's nose passes the obstacle, which lets A pass it closer)
FLOOR_SHARES = (0.0, 0.5, 0.8)


@dataclass(frozen=True)
class PlannerConfig:
    """The planner's parameters (SI). Flat fields so a TOML table can build it."""

    dt: float = 0.1  # QP sample step, s
    horizon: float = 5.0  # planning horizon, s (paper: 90-120 m of road)
    weight_vy: float = 1.0  # p in eq. (10), on v_y^2
    weight_ay: float = 1.0  # q, on a_y^2
    weight_jerk: float = 0.1  # r, on j_y^2
    vy_max: float = 3.0  # lateral speed limit, m/s (eq. 9's v_ymax)
    heading_max: float = 0.2  # path heading limit, rad (caps v_y at low speed)
    ay_share: float = 0.8  # share of mu*g the lateral acceleration may use
    ay_cg_room: bool = True  # keep room in the a_y bound for the CG's yaw-acceleration part
    # (`_ay_limit`); false: the whole share for reference point A (the `limit` profile)
    jerk_max: float = 10.0  # lateral jerk limit, m/s^3
    jerk_rate_share: float = 0.0  # > 0: the jerk limit is at least this share of the jerk the
    # steering actuator's rate limit gives at the plan's speed (the `limit` profile; 0: off)
    end_tolerance: float = 0.1  # Delta y, eq. (7), m
    end_vy_tolerance: float = 0.05  # |v_y| at the horizon end, m/s
    end_ay_tolerance: float = 0.1  # |a_y| at the horizon end, m/s^2
    extra_margin: float = 0.05  # lateral clearance beyond eqs. (8-9), m
    footprint_heading: bool = False  # a near obstacle bounds A by the footprint at the path's
    # headings (`controller.corridor`, heading floors `FLOOR_SHARES`), not swept over all
    # headings up to heading_max (the `limit` profile)
    clearance: float = 0.5  # m, clearance aimed for first (no further than the end lane's
    # centre, or the corridor's middle within the lane), extra_margin only if that has no path
    edge_margin: float = 0.0  # clearance of the ego's side from the road or lane edge, m
    occupancy: float = 0.25  # a road user reaching this far into a lane occupies it, m
    lane_change: bool = True  # consider evasions into the neighbouring lane
    in_lane: bool = True  # consider evasions within the ego lane (returning to its centre)
    min_speed: float = 3.0  # below this the planner does not steer, m/s
    brake_share: float = 0.0  # share of the friction left beside ay_share the evasion brakes
    # with: brake_share * mu g * sqrt(1 - ay_share^2), planned (issue 14)
    brake_share_stationary: float = 0.0  # brake_share when every target is stationary (the
    # larger applies): braking does not move a stopped car's place, and sheds the speed a car
    # revealed behind it in the target lane would be hit with (issue 14)
    brake_min_speed: float = 10.0  # m/s, the evasion brakes down to this speed, no lower
    brake_delay: float = 0.5  # s, the planned braking acts this long after it is commanded
    # (the controller's tau1 + tau2 / 2); less when the ego already decelerates
    replan_period: float = 0.1  # s
    replan_reset: float = 0.5  # start a replan from the measured state beyond this offset, m
    steer_delay: float = 0.0  # s, a path planned from scratch keeps its lateral acceleration
    # this long, then changes it at most at the jerk limit: the car's response to the steering
    # lags (the `limit` profile; 0: off)
    soft_replan: bool = False  # a replan with no path within the corridor from where the ego is
    # takes the path that leaves it least (`SoftLateralPathQP`), not none (the `limit` profile)
    soft_penalty: float = 1e3  # its cost per metre outside the corridor per sample (eq. 10 units)
    soft_margin: float = 0.05  # m, the lateral clearance to the obstacles of that corridor: the
    # ego is already past the point where the lag behind the path could be held in a margin
    qp_eps: float = 1e-3  # OSQP tolerance before polishing (polishing solves the active set)
    qp_eps_fallback: float = 1e-6  # tolerance to go on with when polishing fails
    qp_max_iter: int = 4000
    # an aimed clearance corridor not solved within this many iterations gives way to the
    # nominal one (issue 18: a near-infeasible aim ran to the 4000-iteration cap)
    qp_aim_max_iter: int = 400

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"PlannerConfig.{f.name} must be finite, got {value}")
        positive = ("dt", "horizon", "vy_max", "heading_max", "jerk_max", "replan_period")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"PlannerConfig.{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 < self.ay_share <= 1.0:
            raise ValueError(f"PlannerConfig.ay_share must be in (0, 1], got {self.ay_share}")
        if self.horizon < 3 * self.dt:
            raise ValueError(f"PlannerConfig.horizon {self.horizon} must span >= 3 steps of dt")
        if not self.heading_max < 0.5 * math.pi:
            raise ValueError(f"PlannerConfig.heading_max must be < pi/2, got {self.heading_max}")
        for name in (
            "end_tolerance",
            "end_vy_tolerance",
            "end_ay_tolerance",
            "extra_margin",
            "clearance",
            "edge_margin",
            "min_speed",
            "brake_share",
            "brake_share_stationary",
            "brake_min_speed",
            "brake_delay",
            "replan_reset",
            "soft_penalty",
            "soft_margin",
            "steer_delay",
            "weight_vy",
            "weight_ay",
            "weight_jerk",
            "jerk_rate_share",
        ):
            if getattr(self, name) < 0.0:
                raise ValueError(f"PlannerConfig.{name} must be >= 0, got {getattr(self, name)}")
        if self.qp_eps <= 0.0 or self.qp_eps_fallback <= 0.0 or self.qp_max_iter < 1:
            raise ValueError(
                "PlannerConfig: qp_eps and qp_eps_fallback must be > 0 and qp_max_iter >= 1, got "
                f"{self.qp_eps}, {self.qp_eps_fallback}, {self.qp_max_iter}"
            )
        if not 1 <= self.qp_aim_max_iter <= self.qp_max_iter:
            raise ValueError(
                "PlannerConfig.qp_aim_max_iter must be in [1, qp_max_iter], got "
                f"{self.qp_aim_max_iter}"
            )
        if not (self.lane_change or self.in_lane):
            raise ValueError("PlannerConfig: at least one of lane_change, in_lane must be true")

    @property
    def samples(self) -> int:
        return int(round(self.horizon / self.dt)) + 1


@dataclass(frozen=True)
class Candidate:
    """One evasion tried: its drivable area and, if solved, the QP's answer."""

    side: int
    kind: str  # "lane_change" | "in_lane"
    corridor: Corridor
    solution: QPSolution | None
    reason: str


@dataclass(frozen=True)
class _Start:
    """Where a plan starts: reference point A's state and the along-road speed."""

    t: float
    x: float
    y: float
    vy: float
    ay: float
    speed: float
    a_now: float = 0.0  # m/s^2, the ego's present deceleration (>= 0)
    since: float = 0.0  # s since the evasion began (its braking is planned from then)
    profile: EvasionSpeed | None = None  # the planned braking; None: the speed held
    delay: float = 0.0  # s, the lateral acceleration is held this long (`steer_delay`: only a
    # plan from scratch; a replan's first instants follow the earlier plan, delayed already)

    def speeds(self, t: np.ndarray) -> np.ndarray:
        """The planned speed along the road at times `t` from the start."""
        if self.profile is None:
            return np.full_like(t, self.speed)
        return self.profile.speed(t)

    def travel(self, t: np.ndarray) -> np.ndarray:
        """The distance along the road covered by times `t` from the start."""
        if self.profile is None:
            return self.speed * t
        return self.profile.travel(t)

    @property
    def lowest_speed(self) -> float:
        return self.speed if self.profile is None else self.profile.lowest


@dataclass(frozen=True)
class _Evasion:
    """Which evasion a candidate is: its side (1 left, -1 right), kind (`lane_change` or
    `in_lane`), the lateral position it ends at and the one it starts from (road y, m)."""

    side: int
    kind: str
    y_end: float
    origin: float


@dataclass(frozen=True)
class _Memory:
    """What the planner keeps of the plan it returned last, to replan continuously."""

    plan: Plan
    start: _Start
    side: int
    kind: str
    y_end: float
    origin: float
    states: np.ndarray
    dual: np.ndarray
    track_ids: frozenset[int] = frozenset()  # the tracks the plan was made with


class EvasionPlannerQP:
    """The paper's multi-constraint evasive path planner on OSQP (implements EvasionPlanner)."""

    def __init__(self, config: PlannerConfig, vehicle: VehicleConfig) -> None:
        self.config = config
        self.vehicle = vehicle
        self.footprint = EgoFootprint.from_vehicle(vehicle)
        self.t_rel = np.arange(config.samples) * config.dt
        shape = (config.samples, config.dt, config.weight_vy, config.weight_ay, config.weight_jerk)
        solver = {
            "eps": config.qp_eps,
            "eps_polish_fallback": config.qp_eps_fallback,
            "max_iter": config.qp_max_iter,
        }
        self.qp = LateralPathQP(*shape, **solver)
        self.soft_qp: SoftLateralPathQP | None = None
        if config.soft_replan:
            self.soft_qp = SoftLateralPathQP(*shape, **solver, penalty=config.soft_penalty)
        self._memory: _Memory | None = None
        self.candidates: tuple[Candidate, ...] = ()  # the last call's evasions, for plots/tests

    # ---- public API -------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the last plan (a new run starts cold)."""
        self._memory = None
        self.candidates = ()

    def plan(self, ego: EgoState, targets: tuple[Target, ...], road: RoadInfo) -> PlanResult:
        """Plan an evasion from scratch (cold start, seeded with a jerk-limited profile); when
        the braking's wider hazard windows leave no evasion, one at the speed held."""
        held = replace(self._start_from(ego), delay=self.config.steer_delay)
        start = self._braking(held, road, targets)
        result = self._plan_from(start, targets, road)
        if not result.feasible and start.profile is not None:
            result = self._plan_from(held, targets, road)
        return result

    def _plan_from(self, start: _Start, targets: tuple[Target, ...], road: RoadInfo) -> PlanResult:
        problem = self._check(start, road)
        if problem:
            return PlanResult(False, problem)
        windows = self._windows(start, targets)
        strips = self._strips(start, targets)
        centre = self._lane_centre(start.y, road)
        right, left = road_edges(road)
        tried: list[Candidate] = []
        for side in (1, -1):
            lane = centre + side * road.lane_width
            if self.config.lane_change and right < lane < left:
                tried.append(
                    self._candidate(
                        start,
                        road,
                        windows,
                        _Evasion(side, "lane_change", lane, start.y),
                        *_mirrored(tried, "lane_change", centre),
                        strips,
                    )
                )
            if self.config.in_lane:
                tried.append(
                    self._candidate(
                        start,
                        road,
                        windows,
                        _Evasion(side, "in_lane", centre, start.y),
                        *_mirrored(tried, "in_lane", centre),
                        strips,
                    )
                )
        self.candidates = tuple(tried)
        good = [c for c in tried if c.solution is not None]
        if not good:
            reasons = "; ".join(f"{_side_name(c.side)} {c.kind}: {c.reason}" for c in tried)
            self._memory = None
            return PlanResult(False, f"no feasible evasion: {reasons}")
        best = min(good, key=lambda c: c.solution.objective)  # first of equals: left first
        return self._result(start, best, best.corridor.y_end, start.y, targets)

    def replan(
        self, ego: EgoState, targets: tuple[Target, ...], road: RoadInfo, previous: Plan
    ) -> PlanResult:
        """Re-solve the previous plan's evasion from the current time, at `replan_period`.

        Before the period has passed since `previous` started, `previous` is returned as is,
        unless a track has come since this planner made it (a car revealed in the target lane:
        re-solved at once, issue 14).
        """
        cfg = self.config
        mem = self._memory if self._memory is not None and self._memory.plan is previous else None
        new_track = mem is not None and any(t.track_id not in mem.track_ids for t in targets)
        if ego.t < previous.t[0] + cfg.replan_period - 1e-9 and not new_track:
            return PlanResult(True, "previous plan held until the next replan", previous)
        if mem is not None:
            began = mem.start.t - mem.start.since
        else:  # a plan this planner did not keep: braking only if it was braking
            braking = previous.ax is not None and bool(np.any(previous.ax))
            began = float(previous.t[0]) if braking else -math.inf
        held = replace(self._start_from(ego), since=ego.t - began)
        measured = self._braking(held, road, targets)
        result = self._replan_from(measured, targets, road, previous, mem)
        if not result.feasible and measured.profile is not None:  # as `plan`
            result = self._replan_from(held, targets, road, previous, mem)
        return result

    def _replan_from(
        self,
        measured: _Start,
        targets: tuple[Target, ...],
        road: RoadInfo,
        previous: Plan,
        mem: _Memory | None,
    ) -> PlanResult:
        problem = self._check(measured, road)
        if problem:
            return PlanResult(False, problem)
        if mem is None:
            side, kind, y_end, origin = self._evasion_of(previous, road)
            start, seed, seed_dual = measured, None, None
        else:
            side, kind, y_end, origin = mem.side, mem.kind, mem.y_end, mem.origin
            start, seed, seed_dual = self._continue_from(mem, measured)
        windows = self._windows(start, targets)
        evasion = _Evasion(side, kind, y_end, origin)
        strips = self._strips(start, targets)
        cand = self._candidate(start, road, windows, evasion, seed, seed_dual, strips)
        if cand.solution is None and self.soft_qp is not None:
            cand = self._soft(measured, road, windows, evasion, strips, cand)
        self.candidates = (cand,)
        if cand.solution is None:
            self._memory = None
            return PlanResult(False, f"replan {_side_name(side)} {kind}: {cand.reason}")
        return self._result(start, cand, y_end, origin, targets)

    def ax_limit(self, plan: Plan, mu: float, t: float | None = None) -> float:
        """Longitudinal acceleration the plan leaves in the friction circle, m/s^2.

        sqrt((mu g)^2 - a_y^2) with a_y the plan's lateral acceleration at time t (interpolated),
        or its largest magnitude over the plan when t is None.
        """
        if not (math.isfinite(mu) and mu > 0.0):
            raise ValueError(f"ax_limit: mu must be finite and > 0, got {mu}")
        ay = np.abs(np.asarray(plan.ay, dtype=float))
        a_lat = float(ay.max()) if t is None else float(np.interp(t, plan.t, ay))
        return math.sqrt(max((mu * G) ** 2 - a_lat**2, 0.0))

    # ---- building blocks --------------------------------------------------------------------

    def _start_from(self, ego: EgoState) -> _Start:
        """Reference point A's state from the measured CG state (rigid body, small angles)."""
        lr = self.vehicle.lr
        c, s = math.cos(ego.yaw), math.sin(ego.yaw)
        v_lat_body = ego.vy - lr * ego.yaw_rate  # A's body-lateral speed
        return _Start(
            t=ego.t,
            x=ego.x - lr * c,
            y=ego.y - lr * s,
            vy=ego.vx * s + v_lat_body * c,
            ay=ego.ax * s + ego.ay * c,
            speed=ego.vx * c - v_lat_body * s,
            a_now=max(-(ego.ax * c - ego.ay * s), 0.0),
        )

    def _braking(self, start: _Start, road: RoadInfo, targets: tuple[Target, ...]) -> _Start:
        """The start with the evasion's braking: what the friction circle leaves beside the
        lateral share, down to `brake_min_speed` (issue 14: braking continues while steering);
        `brake_share_stationary` of it when every target is stationary."""
        cfg = self.config
        share = cfg.brake_share
        if targets and all(t.motion is MotionClass.STATIONARY for t in targets):
            share = max(share, cfg.brake_share_stationary)
        if share <= 0.0 or not start.speed > cfg.brake_min_speed:
            return start
        mu_g = road.mu_estimate * G
        if not cfg.jerk_max * start.since < cfg.ay_share * mu_g:
            return start
        profile = braking_speed(
            start.speed,
            cfg.horizon,
            mu_g=mu_g,
            since=start.since,
            a_share=cfg.ay_share * mu_g,
            jerk=cfg.jerk_max,
            share=share,
            delay=cfg.brake_delay,
            floor=cfg.brake_min_speed,
            a_now=start.a_now,
        )
        return replace(start, profile=profile)

    def _check(self, start: _Start, road: RoadInfo) -> str:
        road_edges(road)
        if not (math.isfinite(road.mu_estimate) and road.mu_estimate > 0.0):
            raise ValueError(f"RoadInfo.mu_estimate must be finite and > 0, got {road.mu_estimate}")
        values = (start.t, start.x, start.y, start.vy, start.ay, start.speed)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"EgoState must be finite, got A state {start}")
        if start.speed < self.config.min_speed:
            return f"ego speed {start.speed:.2f} m/s below min_speed {self.config.min_speed} m/s"
        return ""

    def _vy_limit(self, speed: float | np.ndarray) -> float | np.ndarray:
        return np.minimum(self.config.vy_max, speed * math.tan(self.config.heading_max))

    def _ay_limit(self, speed: float | np.ndarray, mu: float) -> float | np.ndarray:
        """Bound on the reference point's a_y so that the CG's stays within ay_share * mu * g.

        The CG's lateral acceleration is A's plus lr times the yaw acceleration, about
        lr * j_y / v; with `ay_cg_room` the bound keeps room for that at the jerk limit (at least
        half the share), without it the path has the whole share.
        """
        share = self.config.ay_share * mu * G
        room = np.where(self.config.ay_cg_room, self.vehicle.lr * self.config.jerk_max / speed, 0.0)
        return np.maximum(share - room, 0.5 * share)

    def _jerk_limit(self, speed: float) -> float:
        """The lateral jerk bound: `jerk_max`, or with `jerk_rate_share` the share of what the
        steering rate limit gives in steady cornering, d(a_y)/dt = v^2 / (L + K v^2) * rate."""
        cfg, veh = self.config, self.vehicle
        if cfg.jerk_rate_share <= 0.0:
            return cfg.jerk_max
        k_us = veh.mass / veh.wheelbase * (veh.lr / veh.cf - veh.lf / veh.cr)
        gain = speed * speed / (veh.wheelbase + k_us * speed * speed)
        return max(cfg.jerk_max, cfg.jerk_rate_share * veh.steering_rate_limit * gain)

    def _heading_reach(self, start: _Start, side: int, mu: float) -> np.ndarray:
        """Per sample, the heading towards `side` of the fastest lateral move the limits allow
        from the start (a(t) <= min(a0 + j t, a_max), v_y at most v_y_max): no path heads
        further that way."""
        speeds = start.speeds(self.t_rel)
        v_lim = float(np.max(self._vy_limit(speeds)))
        a_lim = float(np.max(self._ay_limit(speeds, mu)))
        jerk = self._jerk_limit(start.speed)
        v0 = min(max(side * start.vy, -v_lim), v_lim)
        a0 = min(max(side * start.ay, -a_lim), a_lim)
        t = self.t_rel
        ta = np.minimum(t, max(a_lim - a0, 0.0) / jerk)
        vy = np.minimum(v0 + a0 * ta + 0.5 * jerk * ta**2 + a_lim * (t - ta), v_lim)
        return np.arctan2(np.maximum(vy, 0.0), speeds)

    def _strips(self, start: _Start, targets: tuple[Target, ...]) -> dict[int, Strip] | None:
        """With `footprint_heading`, where each target lies along the road per sample relative
        to A, over the ego's speed held and its planned braking (None: off)."""
        if not self.config.footprint_heading:
            return None
        t = self.t_rel
        travels = [start.speed * t]
        if start.profile is not None:
            travels.append(start.travel(t))
        found = {}
        for target in targets:
            motion = ObstacleMotion.from_target(target)
            tc = np.minimum(t, motion.t_stop)
            near = motion.x + motion.vx * tc + 0.5 * motion.ax * tc**2 - motion.half_length
            offsets = [near - (start.x + travel) for travel in travels]
            found[target.track_id] = Strip(
                np.minimum.reduce(offsets), np.maximum.reduce(offsets), 2.0 * motion.half_length
            )
        return found

    def _heading_max(self, speed: float) -> float:
        return math.atan2(float(self._vy_limit(speed)), speed)

    def _lane_centre(self, y: float, road: RoadInfo) -> float:
        return road.lane_index(y) * road.lane_width

    def _windows(self, start: _Start, targets: tuple[Target, ...]) -> tuple[HazardWindow, ...]:
        th = self._heading_max(start.lowest_speed)
        found = []
        for target in targets:
            motion = ObstacleMotion.from_target(target)
            w = hazard_window(
                target.track_id,
                motion,
                start.x,
                start.speed,
                self.footprint,
                th,
                self.config.horizon,
            )
            if start.profile is not None:  # braking as planned, or later or less than planned
                travel = (start.profile.t, start.profile.s)
                braking = braking_hazard_window(
                    target.track_id,
                    motion,
                    start.x,
                    travel,
                    self.footprint,
                    th,
                    self.config.horizon,
                )
                w = _union(w, braking)
            if w is not None:
                found.append(_may_stop_drifting(w, target))
        return tuple(found)

    def _evasion_of(self, plan: Plan, road: RoadInfo) -> tuple[int, str, float, float]:
        """Side, kind, end lane and origin of a plan this planner did not keep (reconstructed)."""
        lr = self.vehicle.lr
        y_end = self._lane_centre(float(plan.y[-1]), road)
        origin = float(plan.y[0] - lr * math.sin(plan.heading[0]))
        kind = "in_lane" if abs(y_end - self._lane_centre(origin, road)) < 1e-9 else "lane_change"
        side = plan.side if plan.side in (1, -1) else (1 if y_end >= origin else -1)
        return side, kind, y_end, origin

    def _continue_from(
        self, mem: _Memory, measured: _Start
    ) -> tuple[_Start, np.ndarray, np.ndarray | None]:
        """The previous plan's state now (if the ego is near it) and the shifted solution."""
        cfg = self.config
        elapsed = measured.t - mem.start.t
        k = min(int(math.floor(elapsed / cfg.dt + 1e-9)), cfg.samples - 1)
        tau = elapsed - k * cfg.dt
        # the previous path where the ego is along the road (it may have braked otherwise than
        # planned), its slope and curvature at the present speed
        if mem.start.profile is None:
            along = min(max((measured.x - mem.start.x) / mem.start.speed, 0.0), self.t_rel[-1])
        else:
            along = float(
                np.interp(measured.x - mem.start.x, mem.start.profile.s, mem.start.profile.t)
            )
        ks = min(int(math.floor(along / cfg.dt + 1e-9)), cfg.samples - 1)
        ts = along - ks * cfg.dt
        y, vy, ay, j = mem.states[ks]
        ratio = measured.speed / float(mem.start.speeds(np.array([along]))[0])
        planned = (
            y + vy * ts + 0.5 * ay * ts**2 + j * ts**3 / 6.0,
            (vy + ay * ts + 0.5 * j * ts**2) * ratio,
            (ay + j * ts) * ratio**2,
        )
        if abs(planned[0] - measured.y) <= cfg.replan_reset:
            start = replace(measured, y=planned[0], vy=planned[1], ay=planned[2])
        else:
            start = measured
        t_old = mem.start.t + self.t_rel
        t_new = measured.t + self.t_rel
        seed = np.column_stack([np.interp(t_new, t_old, mem.states[:, i]) for i in range(4)])
        dual = None
        if abs(tau) < 1e-9 and k > 0:
            dual = _shift_dual(mem.dual, k, cfg.samples)
        return start, seed, dual

    def _candidate(
        self,
        start: _Start,
        road: RoadInfo,
        windows: tuple[HazardWindow, ...],
        evasion: _Evasion,
        seed: np.ndarray | None = None,
        seed_dual: np.ndarray | None = None,
        strips: dict[int, Strip] | None = None,
    ) -> Candidate:
        """The evasion with `clearance` to the obstacles where the drivable area allows it, else
        with the nominal `extra_margin` (less clearance only when that is the only way past).
        With `strips` (`footprint_heading`), each heading floor of `FLOOR_SHARES` in turn until
        one gives a path."""
        if strips is None:
            return self._candidate_at(start, road, windows, evasion, seed, seed_dual)
        cand = None
        for share in FLOOR_SHARES:
            floor = share * self._heading_reach(start, evasion.side, road.mu_estimate)
            cand = self._candidate_at(start, road, windows, evasion, seed, seed_dual, strips, floor)
            if cand.solution is not None:
                break
        assert cand is not None
        return cand

    def _candidate_at(
        self,
        start: _Start,
        road: RoadInfo,
        windows: tuple[HazardWindow, ...],
        evasion: _Evasion,
        seed: np.ndarray | None,
        seed_dual: np.ndarray | None,
        strips: dict[int, Strip] | None = None,
        floor: np.ndarray | None = None,
    ) -> Candidate:
        """`_candidate` with one heading floor (or, without `strips`, the swept footprint)."""
        cfg = self.config
        side, kind = evasion.side, evasion.kind
        geometry = (strips, floor)
        nominal = self._corridor(start, road, windows, evasion, cfg.extra_margin, *geometry)
        if cfg.clearance > cfg.extra_margin and windows and not nominal.blocked:
            wide = self._corridor(start, road, windows, evasion, cfg.clearance, *geometry)
            if not wide.blocked:
                aimed = _bounded_clearance(nominal, wide, kind, cfg.end_tolerance)
                cand = self._solve(
                    start, aimed, road.mu_estimate, side, kind, seed, seed_dual, cfg.qp_aim_max_iter
                )
                if cand.solution is not None:
                    return cand
        return self._solve(start, nominal, road.mu_estimate, side, kind, seed, seed_dual)

    def _soft(
        self,
        start: _Start,
        road: RoadInfo,
        windows: tuple[HazardWindow, ...],
        evasion: _Evasion,
        strips: dict[int, Strip] | None,
        failed: Candidate,
    ) -> Candidate:
        """With `soft_replan`: the evasion from the measured `start` whose path leaves the
        corridor with `soft_margin` to the obstacles (no heading floor nor held direction)
        least, when the hard one has none
        (the ego lags a path at the limit: holding that path asks the tracking to catch up,
        which overshoots). `failed` is kept when even this has none."""
        assert self.soft_qp is not None
        corridor = self._corridor(start, road, windows, evasion, self.config.soft_margin, strips)
        if corridor.blocked:
            return failed
        lower, upper = self._bounds(start, corridor, road.mu_estimate)
        # no lateral-speed sign held near the obstacles either: the ego may already move back
        v_lim = self._vy_limit(start.speeds(self.t_rel))
        lower[1:-1, 1], upper[1:-1, 1] = -v_lim[1:-1], v_lim[1:-1]
        soft = self.soft_qp.solve(lower, upper, self._seed(start, corridor))
        if not soft.solved:
            return failed
        # the smoothest path within the corridor widened by what the least-leaving one takes
        # (the soft problem's large penalty leaves the path's own cost loosely solved)
        y, room = soft.states[:, 0], 2.0 * BOUND_TOLERANCE
        lower[:, 0] = np.minimum(lower[:, 0], y - room)
        upper[:, 0] = np.maximum(upper[:, 0], y + room)
        sol = self.qp.solve(lower, upper, soft.states)
        widened = replace(corridor, y_min=lower[:, 0].copy(), y_max=upper[:, 0].copy())
        return Candidate(evasion.side, evasion.kind, widened, sol if sol.solved else soft, "")

    def _corridor(
        self,
        start: _Start,
        road: RoadInfo,
        windows: tuple[HazardWindow, ...],
        evasion: _Evasion,
        margin: float,
        strips: dict[int, Strip] | None = None,
        floor: np.ndarray | None = None,
    ) -> Corridor:
        """The drivable area of one evasion with `margin` to the obstacles (with `strips`, a
        near one by the footprint at the headings from `floor` up)."""
        cfg = self.config
        side, kind, y_end, origin = evasion.side, evasion.kind, evasion.y_end, evasion.origin
        half_lane = 0.5 * road.lane_width
        if kind == "lane_change":
            right, left = road_edges(road)
            target_lane: tuple[float, float] | None = (y_end - half_lane, y_end + half_lane)
        else:
            right, left = y_end - half_lane, y_end + half_lane
            target_lane = None
        return build_corridor(
            self.t_rel,
            side,
            origin,
            y_end,
            (right + cfg.edge_margin, left - cfg.edge_margin),
            windows,
            self.footprint,
            self._heading_max(start.lowest_speed),
            cfg.end_tolerance,
            margin,
            target_lane,
            cfg.occupancy,
            strips,
            floor,
        )

    def _solve(
        self,
        start: _Start,
        corridor: Corridor,
        mu: float,
        side: int,
        kind: str,
        seed: np.ndarray | None,
        seed_dual: np.ndarray | None,
        max_iter: int | None = None,
    ) -> Candidate:
        """The QP's path through `corridor` within the vehicle limits, or why there is none."""
        if corridor.blocked:
            return Candidate(side, kind, corridor, None, corridor.blocked)
        lower, upper = self._bounds(start, corridor, mu)
        unreachable = self._unreachable(lower, upper)
        if unreachable:
            return Candidate(side, kind, corridor, None, unreachable)
        if seed is None:
            seed = self._seed(start, corridor)
        sol = self.qp.solve(lower, upper, seed, seed_dual, max_iter)
        if not sol.solved:
            return Candidate(side, kind, corridor, None, f"QP {sol.status} ({sol.iterations} it)")
        return Candidate(side, kind, corridor, sol, "")

    def _bounds(
        self, start: _Start, corridor: Corridor, mu: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per-sample state bounds: corridor, vehicle limits, end state, the initial state."""
        cfg = self.config
        n = cfg.samples
        speeds = start.speeds(self.t_rel)
        v_lim = self._vy_limit(speeds)
        a_lim = self._ay_limit(speeds, mu)
        lower = np.empty((n, N_STATES))
        upper = np.empty((n, N_STATES))
        lower[:, 0], upper[:, 0] = corridor.y_min, corridor.y_max
        lower[:, 1], upper[:, 1] = -v_lim, v_lim
        if corridor.side > 0:
            lower[corridor.hold, 1] = 0.0
        else:
            upper[corridor.hold, 1] = 0.0
        if corridor.heading_floor is not None:  # over the sample's interval: here and next
            floor = np.maximum(corridor.heading_floor, np.append(0.0, corridor.heading_floor[:-1]))
            vy_floor = speeds * np.tan(floor)
            if corridor.side > 0:
                lower[:, 1] = np.maximum(lower[:, 1], vy_floor)
            else:
                upper[:, 1] = np.minimum(upper[:, 1], -vy_floor)
        lower[:, 2], upper[:, 2] = -a_lim, a_lim
        jerk = self._jerk_limit(start.speed)
        lower[:, 3], upper[:, 3] = -jerk, jerk
        lower[-1, 1:3] = -cfg.end_vy_tolerance, -cfg.end_ay_tolerance
        upper[-1, 1:3] = cfg.end_vy_tolerance, cfg.end_ay_tolerance
        lower[-1, 3] = upper[-1, 3] = 0.0
        v0, a0 = float(v_lim[0]), float(a_lim[0])
        state0 = (start.y, min(max(start.vy, -v0), v0), min(max(start.ay, -a0), a0))
        if start.delay > 0.0:
            ramp = jerk * np.maximum(self.t_rel[1:] - start.delay, 0.0)
            lower[1:, 2] = np.maximum(lower[1:, 2], np.minimum(state0[2] - ramp, upper[1:, 2]))
            upper[1:, 2] = np.minimum(upper[1:, 2], np.maximum(state0[2] + ramp, lower[1:, 2]))
        lower[0, :3] = upper[0, :3] = state0
        return lower, upper

    def _unreachable(self, lower: np.ndarray, upper: np.ndarray) -> str:
        """Why no path within the limits can reach the corridor (empty if one may)."""
        y0, v0, a0 = lower[0, :3]
        v_lim, a_lim = float(np.max(upper[:, 1])), float(np.max(upper[:, 2]))
        jerk = float(np.max(upper[:, 3]))
        for sign, need in ((1.0, lower[:, 0] - y0), (-1.0, y0 - upper[:, 0])):
            reach = reach_bound(self.t_rel, sign * v0, sign * a0, v_lim, a_lim, jerk)
            late = np.flatnonzero(need > reach + 1e-9)
            if late.size:
                k = int(late[0])
                return (
                    f"cannot move {need[k]:.2f} m {'left' if sign > 0 else 'right'} by "
                    f"t=+{self.t_rel[k]:.2f} s within the limits (at most {reach[k]:.2f} m)"
                )
        return ""

    def _seed(self, start: _Start, corridor: Corridor) -> np.ndarray:
        """A jerk-limited move to where the corridor needs the ego, held, then to the end lane.

        The move is the smoothest of a few durations that stays inside the corridor up to the
        last hazard window; an evasion within the lane returns to its centre after it.
        """
        cfg = self.config
        t, s = self.t_rel, corridor.side
        need = corridor.y_min[:-1] if s > 0 else corridor.y_max[:-1]
        active = corridor.hold[:-1] | (s * (need - start.y) > cfg.end_tolerance)
        k_last = int(np.flatnonzero(active)[-1]) if active.any() else 0
        extreme = float(need[active].max() if s > 0 else need[active].min()) if k_last else start.y
        target = corridor.y_end if s * (corridor.y_end - extreme) >= 0.0 else extreme
        durations = np.linspace(cfg.horizon - cfg.dt, 4.0 * cfg.dt, 12)
        ys = start.y + (target - start.y) * lane_change_shape(t[: k_last + 1] / durations[:, None])
        inside = np.all(
            (ys >= corridor.y_min[: k_last + 1] - 1e-6)
            & (ys <= corridor.y_max[: k_last + 1] + 1e-6),
            axis=1,
        )
        duration = float(durations[int(np.argmax(inside))] if inside.any() else durations[-1])
        best = lane_change_profile(t, 0.0, duration, start.y, target)
        if target != corridor.y_end:
            t_back = t[k_last]
            back = lane_change_profile(
                t, t_back, cfg.horizon - t_back, 0.0, corridor.y_end - target
            )
            best = best + back
        return best

    def _result(
        self,
        start: _Start,
        cand: Candidate,
        y_end: float,
        origin: float,
        targets: tuple[Target, ...],
    ) -> PlanResult:
        assert cand.solution is not None
        plan = self._to_plan(start, cand)
        self._memory = _Memory(
            plan=plan,
            start=start,
            side=cand.side,
            kind=cand.kind,
            y_end=y_end,
            origin=origin,
            states=cand.solution.states,
            dual=cand.solution.dual,
            track_ids=frozenset(t.track_id for t in targets),
        )
        return PlanResult(
            True,
            f"{_side_name(cand.side)} {cand.kind} to y={y_end:.2f} m, "
            f"cost {cand.solution.objective:.4g}",
            plan,
        )

    def _to_plan(self, start: _Start, cand: Candidate) -> Plan:
        """The reference point's QP states as the CG path tracking follows (kinematic vehicle)."""
        assert cand.solution is not None
        lr, v = self.vehicle.lr, start.speeds(self.t_rel)
        y, vy, ay, j = cand.solution.states.T
        x = start.x + start.travel(self.t_rel)
        ax = np.zeros_like(v) if start.profile is None else -start.profile.brake_demand(self.t_rel)
        heading = np.arctan2(vy, v)
        den = v * v + vy * vy
        rate = v * ay / den
        rate_dot = v * j / den - 2.0 * v * ay * ay * vy / den**2
        rate_dot = rate_dot + ax * ay * (vy * vy - v * v) / den**2  # the speed's own change
        c, s = np.cos(heading), np.sin(heading)
        shift = lr * s
        corridor = cand.corridor
        return Plan(
            t=start.t + self.t_rel,
            x=x + lr * c,
            y=y + shift,
            vy=vy + lr * c * rate,
            ay=ay + lr * (c * rate_dot - s * rate * rate),
            heading=heading,
            curvature=rate / np.sqrt(den),
            side=cand.side,
            ax=ax,
            corridor_min=corridor.y_min + shift,
            corridor_max=corridor.y_max + shift,
            hazard_windows=tuple(
                (start.t + w.t_enter, start.t + min(w.t_exit, self.config.horizon), w.track_id)
                for w in corridor.windows
            ),
        )


def _bounded_clearance(nominal: Corridor, wide: Corridor, kind: str, tolerance: float) -> Corridor:
    """The drivable area aiming for the wide corridor's clearance, bounded so that the aim does
    not overshoot: it asks the ego no further than the end lane's centre (a lane change, which
    also keeps within `tolerance` beyond that centre where the obstacles do not need more) or
    the middle of the nominal corridor (an evasion within the lane, whose room is narrow)."""
    s = nominal.side  # mirrored so that the evasion goes to +y
    low, low_wide = s * nominal.y_min, s * wide.y_min
    high = s * nominal.y_max
    if s < 0:
        low, low_wide, high = -nominal.y_max, -wide.y_max, -nominal.y_min
    end = s * nominal.y_end
    cap = np.full_like(low, end) if kind == "lane_change" else 0.5 * (low + high)
    low = np.minimum(low_wide, np.maximum(low, cap))
    if kind == "lane_change":
        high = np.minimum(high, np.maximum(end + tolerance, low))
    if s > 0:
        return replace(nominal, y_min=low, y_max=high)
    return replace(nominal, y_min=-high, y_max=-low)


def _union(a: HazardWindow | None, b: HazardWindow | None) -> HazardWindow | None:
    """The window covering both (the ego at its speed held and braking as planned)."""
    if a is None or b is None:
        return a if b is None else b
    return replace(
        a,
        t_enter=min(a.t_enter, b.t_enter),
        t_exit=max(a.t_exit, b.t_exit),
        y_low=min(a.y_low, b.y_low),
        y_high=max(a.y_high, b.y_high),
    )


def _may_stop_drifting(window: HazardWindow, target: Target) -> HazardWindow:
    """An oncoming car's window over its lateral positions from now on: it may stop drifting
    at any moment (a plan that counts on it going on across the road is not safe)."""
    if target.motion is not MotionClass.ONCOMING:
        return window
    half = ObstacleMotion.from_target(target).half_width
    return replace(
        window,
        y_low=min(window.y_low, target.y - half),
        y_high=max(window.y_high, target.y + half),
    )


def _shift_dual(dual: np.ndarray, k: int, n: int) -> np.ndarray:
    """The dual iterate moved k samples earlier (rows of the dynamics, then of the bounds)."""
    n_dyn = 3 * (n - 1)
    dyn, box = dual[:n_dyn].reshape(n - 1, 3), dual[n_dyn:].reshape(n, N_STATES)
    dyn = np.vstack([dyn[k:], np.zeros((k, 3))])
    box = np.vstack([box[k:], np.zeros((k, N_STATES))])
    return np.concatenate([dyn.ravel(), box.ravel()])


def _mirrored(
    tried: list[Candidate], kind: str, centre: float
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The other side's solution of this kind mirrored about the lane centre, as a seed.

    Road and obstacles are often nearly symmetric about the ego lane, so the mirror image of
    one side's optimum (states and duals change sign) is close to the other side's.
    """
    for cand in tried:
        if cand.kind == kind and cand.solution is not None:
            states = -cand.solution.states
            states[:, 0] += 2.0 * centre
            return states, -cand.solution.dual
    return None, None


def _side_name(side: int) -> str:
    return "left" if side > 0 else "right"
