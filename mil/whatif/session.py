"""`mil whatif`: one closed-loop run, a fork at the asked instant, the reference branches from
it, and the run's time-to-brake and time-to-steer."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from common.errors import UserError
from mil.kpis import compute_kpis
from mil.loop import EgoGeometry, Fork, Loop, LoopConfig
from mil.scenario import Scenario
from mil.whatif.branches import BRANCH_NAMES, Brancher, Outcome, best
from mil.whatif.criticality import Criticality, criticality
from mil.whatif.reference import first_tracked, trigger_step
from mil.whatif.timeline import run_recorded


@dataclass(frozen=True)
class WhatIf:
    scenario: Scenario
    geometry: EgoGeometry
    kpis: dict[str, Any]
    fork: Fork
    basis: str  # trigger | detect | time
    branches: tuple[Outcome, ...]
    criticality: Criticality

    @property
    def best(self) -> Outcome:
        valid = [o for o in self.branches if o.on_road and o.within_friction]
        return best(valid or list(self.branches))

    def as_json(self) -> dict[str, Any]:
        trigger = self.kpis.get("trigger")
        ttb = self.criticality.ttb
        return {
            "at": _t(self.fork.t),
            "basis": self.basis,
            "branches": [o.as_json() for o in self.branches],
            "best": self.best.name,
            "ttb": _t(ttb),
            "tts": _t(self.criticality.tts),
            "ttb_margin": _t(ttb - trigger["t"]) if ttb is not None and trigger else None,
            "trigger": _t(trigger["t"]) if trigger else None,
            "note": self.criticality.note,
        }


def _t(v: float | None) -> float | None:
    return None if v is None else round(v, 9)


def parse_branches(text: str | None) -> tuple[str, ...]:
    if text is None:
        return BRANCH_NAMES
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in BRANCH_NAMES]
    if bad or not names:
        raise UserError(
            f"--branches {text}: unknown branch {', '.join(bad) or '(none given)'}; "
            f"branches: {', '.join(BRANCH_NAMES)}"
        )
    return tuple(dict.fromkeys(names))


def fork_step(at: str, kpis: dict[str, Any], rec: Any, scenario: Scenario, h: float) -> tuple:
    """(step, basis) of `--at trigger|detect|T` in the recorded run, or a UserError."""
    if at == "trigger":
        k = trigger_step(kpis, h)
        if k is None:
            raise UserError(
                "--at trigger: the run has no trigger (the controller never braked or steered); "
                "use --at detect or a time in seconds"
            )
        return k, "trigger"
    if at == "detect":
        primary = scenario.primary_actor
        k = first_tracked(rec, primary.name) if primary is not None else None
        if k is None:
            raise UserError("--at detect: the primary actor is never tracked in this run")
        return k, "detect"
    try:
        t = float(at)
    except ValueError:
        raise UserError(f"--at {at}: expected trigger, detect or a time in seconds") from None
    end = float(rec.data["t"][-1])
    if not math.isfinite(t) or t < 0.0 or t > end + 1e-9:
        raise UserError(f"--at {at}: outside the run, which lasts from 0 to {end:g} s")
    return round(t / h), "time"


def whatif(
    scenario: Scenario,
    plant: Any,
    controller: Any,
    geometry: EgoGeometry,
    at: str = "trigger",
    branches: tuple[str, ...] = BRANCH_NAMES,
    config: LoopConfig | None = None,
) -> WhatIf:
    """Run `scenario` closed-loop on `plant` (already at its start), fork at `at`, play
    `branches` and measure ttb/tts on the run."""
    from models.plant import PlantInputs

    loop = Loop(scenario, plant, PlantInputs, controller, geometry, config)
    rec, timeline = run_recorded(loop)
    kpis = compute_kpis(scenario, rec, 0.0, geometry)
    k, basis = fork_step(at, kpis, rec, scenario, timeline.h)
    brancher = Brancher(plant, PlantInputs, plant.vehicle)
    fork = timeline.fork_at(k, plant, PlantInputs)
    outcomes = tuple(brancher.reference(fork, n, timeline.commands) for n in branches)
    crit = criticality(timeline, trigger_step(kpis, timeline.h), brancher, ("ttb", "tts"))
    return WhatIf(scenario, geometry, kpis, fork, basis, outcomes, crit)
