"""Cheap deterministic run functions for the campaign machinery tests (no plant, no controller).

`kpis` is a closed-form stand-in for a run: braking from `ego.speed` at `decel` after a delay
against a standing obstacle at `gap`. `slow` is the same after a pause (to interrupt a campaign
midway); `counted` also reports how many runs its worker process has served (reuse check).
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

_SERVED = {"runs": 0, "pid": 0}


def kpis(case: Any) -> dict[str, Any]:
    p = case.overrides
    speed = float(p.get("ego.speed", 20.0))
    gap = float(p.get("gap", 40.0))
    decel = float(p.get("decel", 7.0))
    stop = speed * 0.5 + speed**2 / (2.0 * decel)
    return {
        "collision": stop > gap,
        "final_gap": gap - stop,
        "impact_speed": math.sqrt(max(speed**2 - 2.0 * decel * max(gap - 0.5 * speed, 0.0), 0.0))
        if stop > gap
        else 0.0,
        "wobble": math.sin(speed * gap) * math.exp(-decel),
        "maneuver": "brake",
    }


def slow(case: Any) -> dict[str, Any]:
    time.sleep(0.05)
    return kpis(case)


def counted(case: Any) -> dict[str, Any]:
    if _SERVED["pid"] != os.getpid():
        _SERVED.update(runs=0, pid=os.getpid())
    _SERVED["runs"] += 1
    return {**kpis(case), "served_by_this_worker": _SERVED["runs"]}


def envelope_threshold(speed: float, mu: float) -> float:
    """The smallest gap the stand-in avoids: braking after 0.6 s at 90 % of the friction limit."""
    return 0.6 * speed + speed**2 / (2.0 * 0.9 * mu * 9.81)


def envelope(case: Any) -> dict[str, Any]:
    p = case.overrides
    speed, mu = p["ego.speed"], p["road.friction"]
    collision = p["actor.obstacle.visible.gap"] < envelope_threshold(speed, mu)
    return {"collision": collision, "road_excursion": 0.0, "spin": False}  # on the road
