"""One scenario run: plant FMU and controller wired by the loop, then KPIs, files and plots."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controller.types import Plan
from mil.errors import UserError
from mil.kpis import compute_kpis
from mil.loop import Channel, ControllerLike, EgoGeometry, LoopConfig, Recording, simulate
from mil.scenario import Scenario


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
    from controller.config import build_controller

    try:
        return build_controller(profile)
    except ValueError as exc:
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
    provenance: Mapping[str, Any] | None = None,
) -> RunResult:
    """Run `scenario` in closed loop on the plant FMU with the controller of `profile`.

    `plant` lets a caller (a campaign worker) reuse one Plant instance: it is reset to the
    scenario's start here. With `out_dir` the run's files (and with `plots`, its figures) are
    written there (see `mil.results`), `provenance` into its `run.json`.
    """
    from models.plant import Plant, PlantInputs

    if plant is None:
        from models.fmu_build import ensure_fmu

        plant = Plant(fmu_path or ensure_fmu(), vehicle=scenario.ego.vehicle)
    if plant.vehicle_name != scenario.ego.vehicle:
        plant.reset(vehicle=scenario.ego.vehicle)
    geometry = ego_geometry(plant.vehicle)
    plant.reset(x0=-geometry.cg_to_front, y0=scenario.ego.y, yaw0=0.0, v0=scenario.ego.speed)
    ctrl = controller if controller is not None else make_controller(profile)
    start, cpu_start = time.perf_counter(), time.process_time()
    rec = simulate(scenario, plant, PlantInputs, ctrl, geometry, loop or LoopConfig())
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    kpis = compute_kpis(scenario, rec, wall)
    files: list[Path] = []
    if out_dir is not None:
        files = save_run(out_dir, scenario, kpis, rec, geometry, plots, provenance)
    return RunResult(scenario, kpis, rec, geometry, out_dir, tuple(files), cpu)


def save_run(
    out_dir: Path,
    scenario: Scenario,
    kpis: dict[str, Any],
    rec: Recording,
    geometry: EgoGeometry,
    plots: bool = True,
    provenance: Mapping[str, Any] | None = None,
) -> list[Path]:
    from mil.results import write_run

    files = write_run(out_dir, scenario, kpis, rec.channels, rec.data, provenance=provenance)
    if plots:
        from mil.plots import plot_run

        files += plot_run(scenario, rec, geometry, out_dir / "plots")
    return files
