"""Key performance indicators of one run, under the names `DESIGN.md` fixes for `mil run --json`.

`maneuver` is the most decisive mode the controller reached, ranked
none < warn < brake < precrash < steer < driver (a driver override ends automatic control, so it
ranks last; brake and full brake are both "brake"). Tracking errors count only while steering
(0 when the ego never steered). `final_gap` is to the primary actor and negative once the ego has
passed it. `max_lateral_error` is the distance of the plant's CG from the plan being followed
(the latest plan at each steering sample), `max_lateral_error_first_plan` its distance from the
first evasive plan, where the CG is within that plan's x range: both geometric, from the
recorded pose, not the controller's own diagnostics. `max_abs_ax` and `max_decel` leave out the
t = 0 sample (the plant's settling into its start state, no manoeuvre). `final_speed` below
`SPEED_RESOLUTION` is 0. Extra keys: `trigger` (the first braking, steering or pre-crash cycle
with the thresholds it saw), `trigger_gap`, `contact` (time and actor of the first contact),
`max_decel`, `warning_lead_time` (first warning to the first braking or steering, s; 0 when
braking or steering starts without a warning, None without either), `stop_gap`
(the gap to the primary actor when the ego first comes to rest, below `STOPPED` m/s; None if it
never does), `thresholds_peak` (the largest L_w, L_b, L_s of the run: after a lead's braking is
recognised they jump, paper Fig. 15). Road keeping and stability (`mil.road_keeping`, given the
ego's `geometry`; None without it): `road_excursion` (m, how far the footprint reached beyond
the road edges, 0 on the road throughout), `max_side_slip` (rad, the largest body slip angle
while moving) and `spin` (it exceeded `SPIN_SLIP`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from controller.types import Mode
from mil.loop import MODE_CODES, EgoGeometry, Recording
from mil.road_keeping import SPIN_SLIP, max_side_slip, road_excursion
from mil.scenario import Scenario

# Every key `compute_kpis` returns.
LOOP_KPI_NAMES: tuple[str, ...] = (
    "collision",
    "impact_speed",
    "min_distance",
    "final_gap",
    "maneuver",
    "first_intervention",
    "max_abs_ax",
    "max_abs_ay",
    "max_lateral_error",
    "max_heading_error",
    "max_steer_rate",
    "final_speed",
    "sim_time",
    "wall_time",
    "trigger",
    "trigger_gap",
    "contact",
    "max_decel",
    "stop_gap",
    "thresholds_peak",
    "warning_lead_time",
    "max_lateral_error_first_plan",
    "road_excursion",
    "max_side_slip",
    "spin",
)
# The fork-based KPIs of `mil.whatif.judge` (ttb, tts and ttb_margin only when asked for).
FORK_KPI_NAMES: tuple[str, ...] = ("ref_brake", "ttb", "tts", "ttb_margin")
# What a campaign without its own runner can keep or judge.
KPI_NAMES = LOOP_KPI_NAMES + FORK_KPI_NAMES

# The unit of each numeric KPI (and of the numeric fields of the structured ones), for labels.
KPI_UNITS: dict[str, str] = {
    "impact_speed": "m/s",
    "min_distance": "m",
    "final_gap": "m",
    "max_abs_ax": "m/s^2",
    "max_abs_ay": "m/s^2",
    "max_lateral_error": "m",
    "max_lateral_error_first_plan": "m",
    "max_heading_error": "rad",
    "max_steer_rate": "rad/s",
    "final_speed": "m/s",
    "sim_time": "s",
    "wall_time": "s",
    "trigger_gap": "m",
    "max_decel": "m/s^2",
    "stop_gap": "m",
    "warning_lead_time": "s",
    "ttb": "s",
    "tts": "s",
    "ttb_margin": "s",
    "road_excursion": "m",
    "max_side_slip": "rad",
}

MANEUVER_OF_MODE: dict[Mode, str] = {
    Mode.NORMAL: "none",
    Mode.WARNING: "warn",
    Mode.BRAKE: "brake",
    Mode.FULL_BRAKE: "brake",
    Mode.STEER: "steer",
    Mode.PRECRASH: "precrash",
    Mode.DRIVER: "driver",
}
MANEUVER_RANK = ("none", "warn", "brake", "precrash", "steer", "driver")
_MODE_OF_CODE = {code: mode for mode, code in MODE_CODES.items()}
_ACTING = {Mode.BRAKE, Mode.FULL_BRAKE, Mode.STEER, Mode.PRECRASH}
STOPPED = 0.05  # m/s
SPEED_RESOLUTION = 1e-9  # m/s: slower is standing still (the plant's rest gives denormals)


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _peak(a: np.ndarray) -> float | None:
    finite = a[np.isfinite(a)]
    return float(np.max(finite)) if finite.size else None


def _abs_max(a: np.ndarray) -> float:
    return float(np.max(np.abs(a))) if a.size else 0.0


def _path_distance(px: np.ndarray, py: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Each point's distance from the polyline through (x, y): to its nearest segment."""
    if x.size < 2:
        return np.hypot(px - x[0], py - y[0]) if x.size else np.full(px.shape, np.nan)
    ax, ay, dx, dy = x[:-1], y[:-1], np.diff(x), np.diff(y)
    length2 = dx * dx + dy * dy
    rx, ry = px[:, None] - ax, py[:, None] - ay
    u = np.clip((rx * dx + ry * dy) / np.where(length2 > 0.0, length2, 1.0), 0.0, 1.0)
    return np.min(np.hypot(rx - u * dx, ry - u * dy), axis=1)


def lateral_errors(rec: Recording, steering: np.ndarray) -> tuple[float, float]:
    """The largest distance of the CG from the plan followed at each steering sample, and from
    the first evasive plan (only where the CG is within its x range); 0 without such samples."""
    d, plans = rec.data, rec.plans
    idx = np.flatnonzero(steering)
    if idx.size == 0 or not plans:
        return 0.0, 0.0
    t_plan = np.array([t for t, _ in plans])
    which = np.searchsorted(t_plan, d["t"][idx], side="right") - 1
    followed = 0.0
    for j in np.unique(which[which >= 0]):
        at = idx[which == j]
        p = plans[j][1]
        followed = max(followed, _abs_max(_path_distance(d["x"][at], d["y"][at], p.x, p.y)))
    first = next((p for _, p in plans if p.side != 0), None)
    if first is None:
        return followed, 0.0
    x = d["x"][idx]
    inside = idx[(x >= np.min(first.x)) & (x <= np.max(first.x))]
    to_first = _abs_max(_path_distance(d["x"][inside], d["y"][inside], first.x, first.y))
    return followed, to_first


def compute_kpis(
    scenario: Scenario, rec: Recording, wall_time: float, geometry: EgoGeometry | None = None
) -> dict[str, Any]:
    d = rec.data
    t = d["t"]
    modes = [_MODE_OF_CODE[int(c)] for c in d["mode"]]
    primary = scenario.primary_actor
    true_gap = d[f"{primary.name}.gap"] if primary is not None else np.full_like(t, math.nan)

    def at(i: int) -> dict[str, Any]:
        gap = d["gap"][i] if math.isfinite(d["gap"][i]) else true_gap[i]
        return {"t": float(t[i]), "mode": MANEUVER_OF_MODE[modes[i]], "gap": _finite_or_none(gap)}

    first = next((i for i, m in enumerate(modes) if m is not Mode.NORMAL), None)
    acting = next((i for i, m in enumerate(modes) if m in _ACTING), None)
    warned = next((i for i, m in enumerate(modes) if m is Mode.WARNING), None)
    trigger = None
    if acting is not None:
        trigger = at(acting) | {
            k: _finite_or_none(d[k][acting]) for k in ("L_w", "L_b", "L_s", "ttc_inv")
        }
    maneuver = max((MANEUVER_OF_MODE[m] for m in modes), key=MANEUVER_RANK.index, default="none")
    steering = np.array([m is Mode.STEER for m in modes], dtype=bool)
    swa = d["steering_wheel_angle"]
    h = float(t[1] - t[0]) if t.size > 1 else 1.0
    speed = np.hypot(d["vx"], d["vy"])
    contact = rec.contact
    stopped = np.flatnonzero(speed < STOPPED)
    stop_gap = _finite_or_none(float(true_gap[stopped[0]])) if stopped.size else None
    lateral, lateral_first = lateral_errors(rec, steering)
    ax = d["ax"][1:]  # without the t = 0 sample: the plant settling, no manoeuvre
    final_speed = float(speed[-1]) if speed[-1] >= SPEED_RESOLUTION else 0.0
    excursion = slip = None
    if geometry is not None:
        excursion = road_excursion(d["y"], d["yaw"], geometry, scenario.road)
        slip = max_side_slip(d["side_slip"], speed)
    lead = None
    if acting is not None:
        lead = float(t[acting] - t[warned]) if warned is not None and warned < acting else 0.0
    return {
        "collision": contact is not None,
        "impact_speed": contact.impact_speed if contact is not None else 0.0,
        "min_distance": _finite_or_none(rec.min_distance),
        "final_gap": _finite_or_none(float(true_gap[-1])),
        "maneuver": maneuver,
        "first_intervention": at(first) if first is not None else None,
        "max_abs_ax": _abs_max(ax),
        "max_abs_ay": _abs_max(d["ay"]),
        "max_lateral_error": lateral,
        "max_heading_error": _abs_max(d["heading_error"][steering]),
        "max_steer_rate": _abs_max(np.diff(swa) / h),
        "final_speed": final_speed,
        "sim_time": float(t[-1]),
        "wall_time": wall_time,
        "trigger": trigger,
        "trigger_gap": trigger["gap"] if trigger is not None else None,
        "contact": {"t": contact.t, "actor": contact.actor} if contact is not None else None,
        "max_decel": max(0.0, float(-np.min(ax))) if ax.size else 0.0,
        "stop_gap": stop_gap,
        "thresholds_peak": {k: _peak(d[k]) for k in ("L_w", "L_b", "L_s")},
        "warning_lead_time": lead,
        "max_lateral_error_first_plan": lateral_first,
        "road_excursion": excursion,
        "max_side_slip": slip,
        "spin": None if slip is None else slip > SPIN_SLIP,
    }
