"""Bench section `whatif`: the cost of a fork and of a branch.

fork_us: wall time of one `Loop.fork` (serialized FMU state plus copies of the actors, sensor,
driver and collision monitor) in the middle of stationary-high (median of 200). branch_ms_per_s:
wall time of the `brake` branch per simulated second from that fork (best of 5), what every run's
ref_brake costs. whatif_s: one whole `mil whatif stationary-high` (run, seven branches with the
steering searches, ttb and tts), best of 2.
"""

from __future__ import annotations

import statistics
import time

from mil.loop import Loop
from mil.runner import ego_geometry, make_controller
from mil.scenario import load_scenario
from mil.whatif.branches import Brancher
from mil.whatif.session import whatif
from models.fmu_build import ensure_fmu
from models.plant import Plant, PlantInputs

SCENARIO, FORK_STEP, FORKS, BRANCHES, WHOLE = "stationary-high", 300, 200, 5, 2


def _plant(scenario):
    plant = Plant(ensure_fmu(), vehicle=scenario.ego.vehicle)
    geometry = ego_geometry(plant.vehicle)
    plant.reset(x0=-geometry.cg_to_front, y0=scenario.ego.y, yaw0=0.0, v0=scenario.ego.speed)
    return plant, geometry


def run() -> dict:
    scenario = load_scenario(SCENARIO)
    plant, geometry = _plant(scenario)
    with plant:
        loop = Loop(scenario, plant, PlantInputs, make_controller("paper"), geometry)
        loop.run(until_k=FORK_STEP)
        times = []
        for _ in range(FORKS):
            t0 = time.perf_counter()
            fork = loop.fork()
            times.append(time.perf_counter() - t0)
        brancher = Brancher(plant, PlantInputs, plant.vehicle)
        best = float("inf")
        for _ in range(BRANCHES):
            t0 = time.perf_counter()
            o = brancher.reference(fork, "brake")
            best = min(best, time.perf_counter() - t0)
        simulated = float(o.recording.data["t"][-1]) - fork.t
    whole = float("inf")
    for _ in range(WHOLE):
        plant, geometry = _plant(scenario)
        with plant:
            t0 = time.perf_counter()
            whatif(scenario, plant, make_controller("paper"), geometry)
            whole = min(whole, time.perf_counter() - t0)
    return {
        "fork_us": round(statistics.median(times) * 1e6, 1),
        "branch_ms_per_s": round(best / simulated * 1e3, 2),
        "whatif_s": round(whole, 2),
    }
