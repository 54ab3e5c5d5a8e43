"""One side of the cross-process FMU-state check: run as its own Python process.

`save`: run the manoeuvre for 1 s, serialize the FMU state to a file, then continue 2 s and
write every output of every step. `load`: a fresh instance (other name, other v0) deserializes
that file, takes the time from fmi2GetRealStatus and continues the same 2 s. Only the FMI bytes
cross the process boundary, so the check covers what an importer can move between machines.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2LastSuccessfulTime

H = 0.01
SAVE_AT = 100  # steps of H before the state is taken
CONTINUE = 200  # steps of H after it


def inputs(k: int) -> dict[str, float]:
    """The manoeuvre at step k: alternating steering, then braking, then a friction drop."""
    return {
        "steering_wheel_angle_cmd": 1.5 if (k // 40) % 2 else -1.0,
        "brake_decel_demand": 3.0 if k > 150 else 0.0,
        "mu_rl": 0.4 if k > 220 else 1.0,
        "mu_rr": 0.4 if k > 220 else 1.0,
    }


class Instance:
    """An initialized FMU2Slave with name-based access to its real variables."""

    def __init__(self, unzipped: str, name: str, v0: float) -> None:
        md = read_model_description(unzipped)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        self.fmu = FMU2Slave(
            guid=md.guid, unzipDirectory=unzipped, modelIdentifier="VehiclePlant", instanceName=name
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.setReal([self.vr["v0"]], [v0])
        self.fmu.exitInitializationMode()

    def run(self, t: float, k0: int, steps: int) -> tuple[float, np.ndarray]:
        """Steps from time t with the manoeuvre's inputs k0.. and returns every output row."""
        rows = np.empty((steps, len(self.outputs)))
        for i in range(steps):
            u = inputs(k0 + i)
            self.fmu.setReal([self.vr[n] for n in u], list(u.values()))
            self.fmu.doStep(t, H)
            t += H
            rows[i] = self.fmu.getReal(self.outputs)
        return t, rows

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def save(unzipped: str, state_file: Path, rows_file: Path) -> None:
    inst = Instance(unzipped, "saver", v0=22.0)
    t, _ = inst.run(0.0, 0, SAVE_AT)
    state = inst.fmu.getFMUstate()
    state_file.write_bytes(inst.fmu.serializeFMUstate(state))
    inst.fmu.freeFMUstate(state)
    _, rows = inst.run(t, SAVE_AT, CONTINUE)
    rows_file.write_bytes(rows.tobytes())
    inst.close()


def load(unzipped: str, state_file: Path, rows_file: Path) -> None:
    inst = Instance(unzipped, "loader", v0=5.0)
    state = inst.fmu.deSerializeFMUstate(state_file.read_bytes())
    inst.fmu.setFMUstate(state)
    inst.fmu.freeFMUstate(state)
    t = inst.fmu.getRealStatus(fmi2LastSuccessfulTime)
    _, rows = inst.run(t, SAVE_AT, CONTINUE)
    rows_file.write_bytes(rows.tobytes())
    inst.close()


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("role", choices=["save", "load"])
    parser.add_argument("unzipped", help="the FMU's extracted folder")
    parser.add_argument("state_file", type=Path)
    parser.add_argument("rows_file", type=Path)
    args = parser.parse_args(argv)
    (save if args.role == "save" else load)(args.unzipped, args.state_file, args.rows_file)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
