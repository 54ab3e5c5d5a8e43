"""Closed-loop real-time factor of each paper run: simulated seconds per wall second, one core.

Each of the seven runs is simulated REPEATS times, without plots or files, on one reused Plant
instance, and the fastest repetition is reported: the first also fills the process's caches (the
MPC's speed-band models, built on first use), the others show the run as a campaign worker that
has run before sees it, and the best of them is the least disturbed by other processes. The wall
time is the loop's alone (plant, actors, sensor, controller, collision check, recorder), not the
FMU build or the controller's construction. `rtf` is per wall second as DESIGN.md asks;
`rtf_cpu` per second of this process's CPU time, the same figure on a machine shared with others.
Where the OS allows it (Linux), the process is pinned to one CPU while it measures, so threaded
numerics cannot borrow a second core.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

REPEATS = 3  # simulations per run; the fastest is reported


def _threads() -> list[int]:
    """Every thread of this process (affinity is per thread on Linux)."""
    return [int(tid) for tid in os.listdir("/proc/self/task")]


@contextmanager
def _one_core() -> Iterator[None]:
    if not (hasattr(os, "sched_setaffinity") and os.path.isdir("/proc/self/task")):
        yield
        return
    cpus = os.sched_getaffinity(0)
    for tid in _threads():
        os.sched_setaffinity(tid, {min(cpus)})
    try:
        yield
    finally:
        for tid in _threads():
            os.sched_setaffinity(tid, cpus)


def run(names: tuple[str, ...] | None = None) -> dict[str, Any]:
    """{scenario: {rtf, rtf_cpu, sim_time, wall_time, collision}} for `names` (default: all 7)."""
    from mil.reproduce import PAPER_RUNS
    from mil.runner import run_scenario
    from mil.scenario import load_scenario
    from models.fmu_build import ensure_fmu
    from models.plant import Plant

    plant = Plant(ensure_fmu(), vehicle="sedan")
    out: dict[str, Any] = {}
    for name in names or PAPER_RUNS:
        scenario = load_scenario(name)
        results = []
        with _one_core():
            for _ in range(REPEATS):
                results.append(run_scenario(scenario, plant=plant, plots=False))
        result = min(results, key=lambda r: r.kpis["wall_time"])
        k = result.kpis
        out[name] = {
            "rtf": k["sim_time"] / k["wall_time"],
            "rtf_cpu": k["sim_time"] / result.cpu_time,
            "sim_time": k["sim_time"],
            "wall_time": k["wall_time"],
            "collision": k["collision"],
            "repeats": REPEATS,
        }
    return out
