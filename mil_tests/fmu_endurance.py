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

from fmpy import calloc, free, read_model_description
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2StepFinishedTYPE,
)

WARMUP = 100
PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_bytes() -> int:
    """Resident set size of this process."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE


def _bind(lib: ctypes.CDLL) -> None:
    p, d, u, sz = ctypes.c_void_p, ctypes.c_double, ctypes.c_uint, ctypes.c_size_t
    i = ctypes.c_int
    signatures = {
        "fmi2Instantiate": ([ctypes.c_char_p, i, ctypes.c_char_p, ctypes.c_char_p, p, i, i], p),
        "fmi2FreeInstance": ([p], None),
        "fmi2SetupExperiment": ([p, i, d, d, i, d], i),
        "fmi2EnterInitializationMode": ([p], i),
        "fmi2ExitInitializationMode": ([p], i),
        "fmi2SetReal": ([p, ctypes.POINTER(u), sz, ctypes.POINTER(d)], i),
        "fmi2DoStep": ([p, d, d, i], i),
        "fmi2GetFMUstate": ([p, ctypes.POINTER(p)], i),
        "fmi2SetFMUstate": ([p, p], i),
        "fmi2FreeFMUstate": ([p, ctypes.POINTER(p)], i),
        "fmi2SerializedFMUstateSize": ([p, p, ctypes.POINTER(sz)], i),
        "fmi2SerializeFMUstate": ([p, p, ctypes.c_char_p, sz], i),
        "fmi2Terminate": ([p], i),
    }
    for name, (args, res) in signatures.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res


def run(unzipped: str, cycles: int, leak_states: bool) -> dict[str, float]:
    md = read_model_description(unzipped)
    lib = ctypes.CDLL(os.path.join(unzipped, "binaries", "linux64", "VehiclePlant.so"))
    _bind(lib)
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda *a: None)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    cb.stepFinished = fmi2StepFinishedTYPE()
    cb_ref = ctypes.byref(cb)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    vrs = (ctypes.c_uint * 2)(vr["v0"], vr["steering_wheel_angle_cmd"])
    vals = (ctypes.c_double * 2)(20.0, 1.0)
    name, guid, res = b"endurance", md.guid.encode(), b"file:///nowhere"
    state = ctypes.c_void_p()
    size = ctypes.c_size_t()
    buf = ctypes.create_string_buffer(1)
    failures = 0
    rss_warm = 0

    for k in range(cycles):
        if k == WARMUP:
            rss_warm = rss_bytes()
        c = lib.fmi2Instantiate(name, 1, guid, res, cb_ref, 0, 0)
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
