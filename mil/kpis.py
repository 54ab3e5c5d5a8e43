"""Key performance indicators of one run, under the names `DESIGN.md` fixes for `mil run --json`.

`maneuver` is the most decisive mode the controller reached, ranked
none < warn < brake < precrash < steer < driver (a driver override ends automatic control, so it
ranks last; brake and full brake are both "brake"). Tracking errors count only while steering
(0 when the ego never steered). `final_gap` is to the primary actor and negative once the ego has
passed it. Extra keys: `trigger` (the first braking, steering or pre-crash cycle with the
thresholds it saw), `trigger_gap`, `contact` (time and actor of the first contact),
`max_decel`, `warning_lead_time` (first warning to the first braking or steering, s), `stop_gap`
(the gap to the primary actor when the ego first comes to rest, below `STOPPED` m/s; None if it
never does), `thresholds_peak` (the largest L_w, L_b, L_s of the run: after a lead's braking is
recognised they jump, paper Fig. 15).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from controller.types import Mode
from mil.loop import MODE_CODES, Recording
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
)
# The fork-based KPIs of `mil.whatif.judge` (ttb, tts and ttb_margin only when asked for).
FORK_KPI_NAMES: tuple[str, ...] = ("ref_brake", "ttb", "tts", "ttb_margin")
# What a campaign without its own runner can keep or judge.
KPI_NAMES = LOOP_KPI_NAMES + FORK_KPI_NAMES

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


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _peak(a: np.ndarray) -> float | None:
    finite = a[np.isfinite(a)]
    return float(np.max(finite)) if finite.size else None


def _abs_max(a: np.ndarray) -> float:
    return float(np.max(np.abs(a))) if a.size else 0.0


def compute_kpis(scenario: Scenario, rec: Recording, wall_time: float) -> dict[str, Any]:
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
    return {
        "collision": contact is not None,
        "impact_speed": contact.impact_speed if contact is not None else 0.0,
        "min_distance": _finite_or_none(rec.min_distance),
        "final_gap": _finite_or_none(float(true_gap[-1])),
        "maneuver": maneuver,
        "first_intervention": at(first) if first is not None else None,
        "max_abs_ax": _abs_max(d["ax"]),
        "max_abs_ay": _abs_max(d["ay"]),
        "max_lateral_error": _abs_max(d["lateral_error"][steering]),
        "max_heading_error": _abs_max(d["heading_error"][steering]),
        "max_steer_rate": _abs_max(np.diff(swa) / h),
        "final_speed": float(speed[-1]),
        "sim_time": float(t[-1]),
        "wall_time": wall_time,
        "trigger": trigger,
        "trigger_gap": trigger["gap"] if trigger is not None else None,
        "contact": {"t": contact.t, "actor": contact.actor} if contact is not None else None,
        "max_decel": max(0.0, float(-np.min(d["ax"]))),
        "stop_gap": stop_gap,
        "thresholds_peak": {k: _peak(d[k]) for k in ("L_w", "L_b", "L_s")},
        "warning_lead_time": (
            float(t[acting] - t[warned])
            if acting is not None and warned is not None and warned < acting
            else None
        ),
    }
