"""Shared helpers of the what-if tests: a plant at a scenario's start, a closed-loop run with
its timeline, and the channels that belong to the plant and the world (not the controller)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mil.kpis import compute_kpis
from mil.loop import Loop
from mil.runner import ego_geometry, make_controller
from mil.scenario import Scenario
from mil.whatif.branches import Brancher
from mil.whatif.timeline import run_recorded
from models.plant import Plant, PlantInputs

# Channels a branch shares with a closed-loop run: plant outputs, applied inputs, the driver and
# the actors; the controller's own diagnostics and the sensor's list are not among them.
CONTROLLER_CHANNELS = {
    "cmd_steering_wheel_angle",
    "cmd_brake_decel",
    "cmd_drive_torque",
    "mode",
    "a_target",
    "target_id",
    "gap",
    "L_w",
    "L_b",
    "L_s",
    "ttc_inv",
    "lateral_error",
    "heading_error",
    "n_objects",
}


def world_channels(names: Any) -> list[str]:
    return [n for n in names if n not in CONTROLLER_CHANNELS and not n.endswith(".detected")]


def start_plant(fmu: Path, scenario: Scenario) -> tuple[Plant, Any]:
    plant = Plant(fmu, vehicle=scenario.ego.vehicle)
    geometry = ego_geometry(plant.vehicle)
    plant.reset(x0=-geometry.cg_to_front, y0=scenario.ego.y, yaw0=0.0, v0=scenario.ego.speed)
    return plant, geometry


def recorded_run(fmu: Path, scenario: Scenario, profile: str = "paper"):
    """(plant, recording, timeline, kpis, brancher) of one closed-loop run."""
    plant, geometry = start_plant(fmu, scenario)
    loop = Loop(scenario, plant, PlantInputs, make_controller(profile), geometry)
    rec, timeline = run_recorded(loop)
    kpis = compute_kpis(scenario, rec, 0.0)
    return plant, rec, timeline, kpis, Brancher(plant, PlantInputs, plant.vehicle)
