"""One scenario run: plant FMU and controller wired by the loop, then KPIs, files and plots."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from common.errors import UserError
from controller.types import Plan
from mil.kpis import compute_kpis
from mil.loop import Channel, ControllerLike, EgoGeometry, Loop, LoopConfig, Recording
from mil.scenario import Scenario
from mil.whatif.judge import judge_against_forks
from mil.whatif.timeline import run_recorded


@dataclass(frozen=True)
class RunResult:
    """What a run gives: KPIs (the `mil run --json` object) and the recorded time series."""

    scenario: Scenario
    kpis: dict[str, Any]
    recording: Recording
    geometry: EgoGeometry
    out_dir: Path | None = None
    files: tuple[Path, ...] = ()
    cpu_time: float = 0.0  # s of this process's CPU over the loop (beside kpis["wall_time"])
    notes: tuple[str, ...] = ()  # what a user's plant FMU lacks (see models.mapped_plant)

    @property
    def timeseries(self) -> dict[str, np.ndarray]:
        return self.recording.data

    @property
    def channels(self) -> tuple[Channel, ...]:
        return self.recording.channels

    @property
    def plans(self) -> tuple[tuple[float, Plan], ...]:
        return self.recording.plans


def ego_geometry(vehicle: Mapping[str, float]) -> EgoGeometry:
    """The footprint and axle positions from the plant's applied parameters."""
    return EgoGeometry(
        length=vehicle["length"],
        width=vehicle["width"],
        cg_to_front=vehicle["cg_to_front"],
        lf=vehicle["lf"],
        lr=vehicle["lr"],
    )


def make_controller(profile: str) -> ControllerLike:
    from mil.controller_files import controller_for

    try:
        return controller_for(profile)
    except UserError as exc:
        raise UserError(f"--profile {profile}: {exc}") from None


def run_scenario(
    scenario: Scenario,
    *,
    fmu_path: Path | None = None,
    plant: Any = None,
    profile: str = "paper",
    out_dir: Path | None = None,
    plots: bool = True,
    controller: ControllerLike | None = None,
    loop: LoopConfig | None = None,
    reference: bool = True,
    criticality: tuple[str, ...] = (),
    provenance: Mapping[str, Any] | None = None,
    mf4: bool | None = None,
) -> RunResult:
    """Run `scenario` in closed loop on the plant FMU with the controller of `profile`.

    `plant` lets a caller (a campaign worker) reuse one Plant instance: it is reset to the
    scenario's start here. A scenario (or its vehicle file) with a `[plant]` table runs on that
    FMU instead (a given `plant` is used only if it is that FMU). With `reference` the KPIs carry
    `ref_brake` (full braking forked from the trigger, see `mil.whatif.reference`);
    `criticality` may ask for `ttb` and `tts`. With `out_dir` the run's files (and with
    `plots`, its figures) are written there (see `mil.results`), `provenance` into its
    `run.json`; `mf4` says whether `timeseries.mf4` is written (None: when asammdf is installed).
    """
    from models.plant import PlantInputs

    plant, geometry = start_plant(scenario, fmu_path, plant)
    ctrl = controller if controller is not None else make_controller(profile)
    start, cpu_start = time.perf_counter(), time.process_time()
    bench = Loop(scenario, plant, PlantInputs, ctrl, geometry, loop or LoopConfig())
    if reference or criticality:
        rec, timeline = run_recorded(bench)
    else:
        rec, timeline = bench.run(), None
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    kpis = compute_kpis(scenario, rec, wall, geometry)
    if timeline is not None:
        kpis.update(judge_against_forks(kpis, rec, timeline, plant, reference, criticality))
    files: list[Path] = []
    if out_dir is not None:
        files = save_run(out_dir, scenario, kpis, rec, geometry, plots, provenance, mf4)
    notes = tuple(getattr(plant, "notes", ()))
    return RunResult(scenario, kpis, rec, geometry, out_dir, tuple(files), cpu, notes)


def start_plant(
    scenario: Scenario, fmu_path: Path | None = None, plant: Any = None
) -> tuple[Any, EgoGeometry]:
    """The scenario's plant (its own `[plant]` FMU, else `plant` or the built-in one at
    `fmu_path`), reset to the scenario's start, and the ego geometry it gives."""
    from models.plant import Plant

    spec = plant_spec(scenario)
    if spec is not None and getattr(plant, "spec", None) != spec:
        from models.mapped_plant import MappedPlant

        plant = MappedPlant(spec, vehicle=scenario.ego.vehicle)
    elif spec is None and getattr(plant, "spec", None) is not None:
        plant = None
    if plant is None:
        from models.fmu_build import ensure_fmu

        plant = Plant(fmu_path or ensure_fmu(), vehicle=scenario.ego.vehicle)
    if plant.vehicle_name != scenario.ego.vehicle:
        plant.reset(vehicle=scenario.ego.vehicle)
    geometry = ego_geometry(plant.vehicle)
    plant.reset(x0=-geometry.cg_to_front, y0=scenario.ego.y, yaw0=0.0, v0=scenario.ego.speed)
    return plant, geometry


def plant_spec(scenario: Scenario) -> Any:
    """The user's plant FMU of a scenario: its own `[plant]`, else its vehicle file's, else
    None (the built-in plant)."""
    if scenario.plant is not None:
        return scenario.plant
    from models.vehicle_params import load_vehicle_set

    return load_vehicle_set(scenario.ego.vehicle).plant


def save_run(
    out_dir: Path,
    scenario: Scenario,
    kpis: dict[str, Any],
    rec: Recording,
    geometry: EgoGeometry,
    plots: bool = True,
    provenance: Mapping[str, Any] | None = None,
    mf4: bool | None = None,
) -> list[Path]:
    from mil.results import write_run

    files = write_run(
        out_dir, scenario, kpis, rec.channels, rec.data, mdf=mf4, provenance=provenance
    )
    if plots:
        from mil.plots import plot_run

        files += plot_run(scenario, rec, geometry, out_dir / "plots")
    return files
