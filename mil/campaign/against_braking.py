"""Per sweep (family), how a campaign's runs compare with full braking and how close evasions pass.

The general-traffic issue judges a campaign per family: the runs worse than the what-if
`ref_brake` branch, the interventions (a braking, steering or pre-crash cycle: `trigger`) and the
warnings where none should be (the false-positive families), and over the evasions (`maneuver`
steer) the minimum distance to any object (`min_distance`: for a run that steers past, the
clearance at the passing moment, so the issue's lateral clearance).
"""

from __future__ import annotations

import statistics
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from mil.whatif.reference import worse_than_braking

CLEARANCE_AIM = 0.5  # m, the clearance an evasion aims for where the corridor allows (issue 14)


@dataclass(frozen=True)
class SweepOutcome:
    """One family's counts against braking, and its evasions' clearance; a count is None where
    the campaign does not keep the KPI it needs (a `kpis` list without it)."""

    sweep: str
    runs: int
    with_reference: int  # runs that carry a ref_brake branch
    worse: int  # runs worse than full braking (`worse_than_braking`)
    collisions: int | None
    warnings_only: int | None  # a warning and no braking, steering or pre-crash cycle
    interventions: int | None  # a braking, steering or pre-crash cycle (`trigger`)
    evasions: int | None  # runs whose most decisive manoeuvre is steering
    clearance_median: float | None  # m, median of the evasions' min_distance
    clearance_below_aim: int | None  # evasions passing closer than CLEARANCE_AIM


def _count(kpis: list[dict[str, Any]], keys: tuple[str, ...], pred: Any) -> int | None:
    """How many runs satisfy `pred`, None if no run keeps all of `keys`."""
    kept = [k for k in kpis if all(key in k for key in keys)]
    return sum(bool(pred(k)) for k in kept) if kept else None


def _outcome(sweep: str, kpis: list[dict[str, Any]]) -> SweepOutcome:
    evasions = [k for k in kpis if k.get("maneuver") == "steer"]
    clearances = [k["min_distance"] for k in evasions if k.get("min_distance") is not None]
    kept = any("maneuver" in k and "min_distance" in k for k in kpis)
    return SweepOutcome(
        sweep=sweep,
        runs=len(kpis),
        with_reference=sum(k.get("ref_brake") is not None for k in kpis),
        worse=sum(worse_than_braking(k) for k in kpis),
        collisions=_count(kpis, ("collision",), lambda k: k["collision"]),
        warnings_only=_count(
            kpis, ("maneuver", "trigger"), lambda k: k["maneuver"] == "warn" and not k["trigger"]
        ),
        interventions=_count(kpis, ("trigger",), lambda k: k["trigger"] is not None),
        evasions=_count(kpis, ("maneuver",), lambda k: k["maneuver"] == "steer"),
        clearance_median=statistics.median(clearances) if clearances else None,
        clearance_below_aim=sum(c < CLEARANCE_AIM for c in clearances) if kept else None,
    )


def per_sweep(rows: Iterable[tuple[str, dict[str, Any]]]) -> list[SweepOutcome]:
    """The outcome of each sweep in order of first appearance, then `all` over every run;
    `rows` are (sweep name, KPIs) of finished runs (KPIs {} for a run that errored)."""
    by_sweep: dict[str, list[dict[str, Any]]] = {}
    for sweep, kpis in rows:
        by_sweep.setdefault(sweep, []).append(kpis)
    table = [_outcome(name, kpis) for name, kpis in by_sweep.items()]
    if len(table) > 1:
        table.append(_outcome("all", [k for kpis in by_sweep.values() for k in kpis]))
    return table
