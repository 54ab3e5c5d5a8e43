"""Instantiate/free endurance of the FMU binary, run as its own process (one JSON line out).

Each cycle instantiates, sets up, initializes, steps 10 x 10 ms, takes, serializes, restores and
frees an FMU state, terminates and frees the instance. The resident set size is read from
/proc/self/statm after a warm-up and at the end. All ctypes arguments are built once before the
loop, so the loop itself allocates nothing on the Python side. `--leak-states` skips freeing the
FMU state: the positive control that shows the measurement sees memory the FMU keeps.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import sys
from pathlib import Path

from fmi2_ctypes import CO_SIMULATION, Fmi2, binary_path, doubles, read_variables, uints

WARMUP = 100
PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_bytes() -> int:
    """Resident set size of this process."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE


def run(unzipped: str, cycles: int, leak_states: bool) -> dict[str, float]:
    guid, variables = read_variables(Path(unzipped))
    lib = Fmi2(binary_path(Path(unzipped)), guid)
    callbacks = lib.callbacks()  # kept alive: the FMU holds its function pointers
    cb_ref = ctypes.byref(callbacks)
    vrs = uints([variables["v0"].vr, variables["steering_wheel_angle_cmd"].vr])
    vals = doubles([20.0, 1.0])
    name, res = b"endurance", b"file:///nowhere"
    state = ctypes.c_void_p()
    size = ctypes.c_size_t()
    buf = ctypes.create_string_buffer(1)
    failures = 0
    rss_warm = 0

    for k in range(cycles):
        if k == WARMUP:
            rss_warm = rss_bytes()
        c = lib.fmi2Instantiate(name, CO_SIMULATION, lib.guid, res, cb_ref, 0, 0)
        if not c:
            failures += 1
            continue
        status = lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
        status |= lib.fmi2EnterInitializationMode(c)
        status |= lib.fmi2SetReal(c, vrs, 2, vals)
        status |= lib.fmi2ExitInitializationMode(c)
        for j in range(10):
            status |= lib.fmi2DoStep(c, 0.01 * j, 0.01, 1)
        state.value = None
        status |= lib.fmi2GetFMUstate(c, ctypes.byref(state))
        status |= lib.fmi2SerializedFMUstateSize(c, state, ctypes.byref(size))
        if size.value > len(buf):
            buf = ctypes.create_string_buffer(size.value)  # once: the size never changes
        status |= lib.fmi2SerializeFMUstate(c, state, buf, size)
        status |= lib.fmi2SetFMUstate(c, state)
        if not leak_states:
            status |= lib.fmi2FreeFMUstate(c, ctypes.byref(state))
        status |= lib.fmi2Terminate(c)
        lib.fmi2FreeInstance(c)
        failures += status != 0
    return {
        "cycles": cycles,
        "failures": failures,
        "rss_warm_bytes": rss_warm,
        "rss_end_bytes": rss_bytes(),
        "growth_bytes": rss_bytes() - rss_warm,
        "state_bytes": size.value,
    }


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("unzipped", help="the FMU's extracted folder")
    parser.add_argument("--cycles", type=int, default=10_000)
    parser.add_argument("--leak-states", action="store_true")
    args = parser.parse_args(argv)
    if args.cycles <= WARMUP:
        parser.error(f"--cycles must be more than the {WARMUP} warm-up cycles")
    print(json.dumps(run(args.unzipped, args.cycles, args.leak_states)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
