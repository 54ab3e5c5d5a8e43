"""The reference every run is judged against: full braking from the controller's own first
braking or steering cycle, on the same plant (`ref_brake`), and the verdict "worse than braking".

No hindsight is asked of the controller: when the run collides with an object first tracked
after that trigger (revealed during the manoeuvre), the reference brakes from the first cycle
the object is in the sensor's object list instead.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mil.loop import Recording
from mil.whatif.branches import Brancher
from mil.whatif.timeline import Timeline

IMPACT_TOLERANCE = 1.0  # m/s of impact speed above ref_brake's that counts as worse


def first_tracked(rec: Recording, actor: str) -> int | None:
    """The first sample at which `actor` is in the controller's object list."""
    seen = np.flatnonzero(rec.data[f"{actor}.detected"] > 0.5)
    return int(seen[0]) if seen.size else None


def trigger_step(kpis: dict[str, Any], h: float) -> int | None:
    """The communication step of the run's trigger (first braking or steering cycle), or None."""
    trigger = kpis.get("trigger")
    return None if trigger is None else round(trigger["t"] / h)


def reference_instant(kpis: dict[str, Any], rec: Recording, h: float) -> tuple[int, str] | None:
    """(step, basis) of the reference fork: the trigger, or the colliding object's first
    tracking when that came after it; None without a trigger."""
    k = trigger_step(kpis, h)
    if k is None:
        return None
    contact = kpis.get("contact")
    if contact is not None:
        k_seen = first_tracked(rec, contact["actor"])
        if k_seen is not None and k_seen > k:
            return k_seen, f"first tracked {contact['actor']}"
    return k, "trigger"


def ref_brake(
    kpis: dict[str, Any], rec: Recording, timeline: Timeline, brancher: Brancher
) -> dict[str, Any] | None:
    """The `ref_brake` KPI: {"at", "basis", "collision", "impact_speed", "min_distance"}."""
    instant = reference_instant(kpis, rec, timeline.h)
    if instant is None:
        return None
    k, basis = instant
    fork = timeline.fork_at(k, brancher.plant, brancher.make_inputs)
    o = brancher.reference(fork, "brake")
    return {
        "at": fork.t,
        "basis": basis,
        "collision": o.collision,
        "impact_speed": o.impact_speed,
        "min_distance": o.min_distance,
    }


def worse_than_braking(kpis: dict[str, Any]) -> bool:
    """The run collides where its `ref_brake` does not, or hits more than 1 m/s harder."""
    ref = kpis.get("ref_brake")
    if not ref or not kpis.get("collision"):
        return False
    if not ref["collision"]:
        return True
    return kpis["impact_speed"] > ref["impact_speed"] + IMPACT_TOLERANCE
