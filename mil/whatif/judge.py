"""The fork-based KPIs of a finished run: `ref_brake`, and on request `ttb`, `tts`,
`ttb_margin` (ttb minus the trigger time: how long before the last point to brake the controller
acted; negative when it acted after it)."""

from __future__ import annotations

from typing import Any

from mil.loop import Recording
from mil.whatif.branches import Brancher
from mil.whatif.criticality import criticality as measure
from mil.whatif.reference import ref_brake, trigger_step
from mil.whatif.timeline import Timeline

CRITICALITY_KPIS = ("ttb", "tts")


def judge_against_forks(
    kpis: dict[str, Any],
    rec: Recording,
    timeline: Timeline,
    plant: Any,
    reference: bool,
    criticality: tuple[str, ...],
) -> dict[str, Any]:
    from models.plant import PlantInputs

    brancher = Brancher(plant, PlantInputs, plant.vehicle)
    out: dict[str, Any] = {}
    if reference:
        out["ref_brake"] = ref_brake(kpis, rec, timeline, brancher)
    if criticality:
        unknown = [c for c in criticality if c not in CRITICALITY_KPIS]
        if unknown:
            raise ValueError(f"unknown criticality measure(s) {unknown}; known: ttb, tts")
        trigger = kpis.get("trigger")
        c = measure(timeline, trigger_step(kpis, timeline.h), brancher, criticality)
        if "ttb" in criticality:
            out["ttb"] = c.ttb
            out["ttb_margin"] = None if c.ttb is None or trigger is None else c.ttb - trigger["t"]
        if "tts" in criticality:
            out["tts"] = c.tts
    return out
