"""Run functions a worker calls once per run: `job(case) -> dict of KPIs`.

A job is a small picklable value. It is unpickled once per worker process, which then calls it
for every run it is given, so whatever a job caches in its process (the unzipped FMU and its
Plant instance) is built once per worker and reused, reset, across runs.
"""

from __future__ import annotations

import hashlib
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from mil.campaign.case import Case
from mil.errors import UserError


def file_hash(path: Path) -> str:
    """SHA-256 of a file, the FMU's identity in the results."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@cache
def _function(target: str) -> Callable[[Case], dict[str, Any]]:
    module, _, name = target.partition(":")
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise UserError(f"runner {target!r}: cannot load it: {exc}") from None
    if not callable(fn):
        raise UserError(f"runner {target!r}: {name} is not callable")
    return fn


@dataclass(frozen=True)
class FunctionJob:
    """Calls a user function `module:function` with each Case (campaign key `runner`)."""

    target: str
    fmu_hash: str | None = None

    def check(self, case: Case) -> None:
        _function(self.target)

    def __call__(self, case: Case) -> dict[str, Any]:
        return _function(self.target)(case)


@cache
def _plant(fmu_path: str, vehicle: str) -> Any:
    """One Plant per worker process and vehicle: the FMU is unzipped and instantiated once."""
    from models.plant import Plant

    return Plant(Path(fmu_path), vehicle=vehicle)


@dataclass(frozen=True)
class ScenarioJob:
    """Runs a scenario with overrides through the bench's single-run loop on a reused Plant."""

    fmu_path: str
    fmu_hash: str

    def check(self, case: Case) -> None:
        """Refuse a bad override before anything is dispatched; the loader names path and reason."""
        from mil.scenario import load_scenario

        try:
            load_scenario(case.scenario, overrides=case.overrides)
        except UserError as exc:
            raise UserError(f"run {case.run_id} ({case.sweep}): {exc}") from None

    def prepare(self) -> None:
        """Import the loop and instantiate the default sedan's Plant once, before any run."""
        import mil.runner  # noqa: F401

        _plant(self.fmu_path, "sedan")

    def __call__(self, case: Case) -> dict[str, Any]:
        from mil.runner import run_scenario
        from mil.scenario import load_scenario

        scenario = load_scenario(case.scenario, overrides=case.overrides)
        plant = _plant(self.fmu_path, scenario.ego.vehicle)
        result = run_scenario(scenario, plant=plant, profile=case.profile)
        return dict(result.kpis)
