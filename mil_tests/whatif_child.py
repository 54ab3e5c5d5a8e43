"""Child process of WIF-001: continues pickled forks on a fresh plant with the recorded commands
and pickles the recordings back (python -m mil_tests.whatif_child IN OUT)."""

from __future__ import annotations

import pickle
import sys

from mil.loop import Loop
from mil.whatif.timeline import Replay
from models.plant import Plant, PlantInputs


def main(src: str, dst: str) -> None:
    with open(src, "rb") as f:
        jobs = pickle.load(f)
    out = []
    for fmu, fork, commands in jobs:
        with Plant(fmu, vehicle=fork.scenario.ego.vehicle, instance_name="child") as plant:
            loop = Loop.resume(fork, plant, PlantInputs, Replay(commands, fork.config.step))
            out.append(loop.run().data)
    with open(dst, "wb") as f:
        pickle.dump(out, f)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
