"""Seeded fuzzing of the plant FMU's FMI 2.0 API through ctypes, checked against a rule model.

Random call sequences over several instances (wrong order, NaN/Inf/huge/negative values,
unknown value references, NULL where the API lets a caller pass NULL, wrong step times,
FMU states got, set, serialized and corrupted, reset, free and re-instantiate). A reference
model of the FMI 2.0 rules predicts every status; the summary counts disagreements. Only NULL
or valid pointers are ever passed: a dangling one is the caller's undefined behaviour.

    python mil_tests/fmu_fuzz.py --so <fmu>/binaries/linux64/VehiclePlant.so --seed 1 --calls 100000

Prints one JSON summary; exits 1 if any status disagreed with the reference model.
"""

from __future__ import annotations

import argparse
import ctypes
import hashlib
import json
import math
import random
import struct
import sys
from collections import Counter
from ctypes import byref, c_char_p, c_double, c_int, c_size_t, c_void_p
from dataclasses import dataclass, replace
from pathlib import Path

from fmi2_ctypes import (
    CO_SIMULATION,
    DISCARD,
    ERROR,
    INCONSISTENT,
    LAST_SUCCESSFUL_TIME,
    LEGAL,
    MARKER_V0,
    OK,
    STATES,
    TERMINATED_KIND,
    Fmi2,
    Variable,
    doubles,
    poisoned,
    read_variables,
    uints,
)

STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}
BAD_VALUES = (math.nan, math.inf, -math.inf, 1e308, -1e308)
UNKNOWN_VRS = (0, 8, 99, 119, 148, 271, 2**31, 2**32 - 1)
GOOD_STEPS = (1e-6, 0.001, 0.01, 0.0137, 0.05, 0.1)
BAD_STEPS = (0.0, -0.01, math.nan, math.inf, -math.inf, 1e300, 1e308, -1e308, 1000.5)
START_TIMES = (0.0, 0.0, 2.5, -3.0, 1e6, math.nan, math.inf)
MAX_INSTANCES = 4
MAX_SNAPSHOTS = 6
MAX_BLOBS = 4
INTERNAL_STEP_LIMIT = 1e6 * 0.001  # 1e6 internal steps of the default 1 ms
DYNAMIC_PARAMETERS = ("x0", "y0", "yaw0")  # any in-range value keeps the model well-behaved


@dataclass(frozen=True)
class Ref:
    """What the reference model knows of an instance (or of a stored FMU state)."""

    state: str = "instantiated"
    t: float = 0.0
    start: float = 0.0
    stop: float | None = None
    profile: str = "default"


@dataclass
class Live:
    """A live instance: its handle, the environment pointer and name it was given, its Ref."""

    handle: int
    env: int
    name: bytes
    ref: Ref
    logged: bool = True  # False: instantiated with a NULL logger


@dataclass
class Snap:
    """An FMU state the FMU allocated, with the Ref it was taken from."""

    ptr: c_void_p
    ref: Ref


def raw(text: str) -> bytes:
    """The bytes the logger got (fmi2_ctypes decodes them with surrogateescape)."""
    return text.encode("utf-8", "surrogateescape")


def profiles(variables: dict[str, Variable]) -> dict[str, dict[str, float]]:
    """Parameter sets the fuzzer switches between, each over the same keys."""
    keys = sorted(set(INCONSISTENT) | {"v0"})
    default = {k: variables[k].start for k in keys}
    return {
        "default": default,
        # the parameters of the poisoned state (see fmi2_ctypes.poisoned): it diverges
        "unstable": {**default, "v0": MARKER_V0},
        "inconsistent": {**default, **INCONSISTENT},
    }


class Fuzzer:
    """One seeded run: makes calls, predicts each status, counts what disagrees."""

    def __init__(self, fmi: Fmi2, variables: dict[str, Variable], seed: int):
        self.fmi = fmi
        self.vars = [v for v in variables.values() if v.type == "Real"]
        self.booleans = [v for v in variables.values() if v.type == "Boolean"]
        self.by_name = variables
        self.profiles = profiles(variables)
        self.rng = random.Random(seed)
        self.seed = seed
        self.instances: list[Live] = []
        self.snaps: list[Snap] = []
        self.blobs: list[tuple[bytes, Ref]] = []
        self.poison = self.poisoned_blob()
        self.serial_size: int | None = None
        self.env_counter = 0
        self.calls = 0
        self.kinds: Counter[str] = Counter()
        self.statuses: Counter[str] = Counter()
        self.functions: Counter[str] = Counter()
        self.states: Counter[str] = Counter()
        self.mismatches = 0
        self.examples: list[str] = []
        self.digest = hashlib.sha256()

    def poisoned_blob(self) -> tuple[bytes, Ref]:
        """A serialized step-complete state at t = 0 whose next legal step diverges."""
        c = self.fmi.instantiate(b"poison")
        try:
            assert self.fmi.set_reals(c, self.by_name, {"v0": MARKER_V0}) == OK
            assert self.fmi.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
            assert self.fmi.fmi2EnterInitializationMode(c) == OK
            assert self.fmi.fmi2ExitInitializationMode(c) == OK
            blob = poisoned(self.fmi.state_bytes(c))
        finally:
            self.fmi.fmi2FreeInstance(c)
            self.fmi.log = []
        return blob, Ref(state="stepComplete", profile="unstable")

    # ---- bookkeeping ----

    def record(
        self, fn: str, inst: Live | None, expected: int, status: int, kind: str, note: str = ""
    ) -> None:
        """Counts one call and checks its status and log messages against the prediction."""
        self.calls += 1
        self.kinds[kind] += 1
        self.functions[fn] += 1
        self.statuses[STATUS_NAMES.get(status, str(status))] += 1
        self.digest.update(f"{fn}:{status};".encode())
        log, self.fmi.log = self.fmi.log, []
        errors = [m for m in log if m[2] == ERROR]
        problem = ""
        if status != expected:
            problem = f"status {status}, expected {expected}"
        elif inst is None or not inst.logged:
            if log:
                problem = f"messages without a logger: {log}"
        elif any((m[0], raw(m[1])) != (inst.env, inst.name) for m in log):
            problem = f"a message with the wrong environment or name: {log}"
        elif expected == ERROR and not any(fn in m[4] for m in errors):
            problem = f"no error message naming {fn}: {log}"
        elif expected != ERROR and errors:
            problem = f"error messages on a {STATUS_NAMES[expected]} call: {errors}"
        if problem:
            self.fail(fn, inst, f"{note}: {problem}")

    def fail(self, fn: str, inst: Live | None, what: str) -> None:
        """Counts a disagreement with the reference model and keeps the first few."""
        self.mismatches += 1
        if len(self.examples) < 20:
            state = inst.ref.state if inst else "-"
            self.examples.append(f"call {self.calls} {fn} in {state} {what}")

    def pick(self, seq):
        return seq[self.rng.randrange(len(seq))]

    def chance(self, p: float) -> bool:
        return self.rng.random() < p

    # ---- instances ----

    def instantiate(self) -> None:
        """A well-formed instantiation, or one with a bad argument that must give NULL."""
        fmi, rng = self.fmi, self.rng
        self.env_counter += 1
        env = 0x1000 + 16 * self.env_counter
        name = self.pick([b"fz%d" % self.env_counter, b"fuzz%s%n%d", b"\xff\xfe-bytes", b"x"])
        guid, kind = fmi.guid, CO_SIMULATION
        cb = fmi.callbacks(env, logger=self.chance(0.9))
        fault = rng.randrange(10) if len(self.instances) < MAX_INSTANCES else rng.randrange(5)
        if fault == 0:
            guid = self.pick([b"{00000000-0000-0000-0000-000000000000}", None, b""])
        elif fault == 1:
            name = self.pick([None, b""])
        elif fault == 2:
            kind = self.pick([0, 2, -1])
        elif fault == 3:
            cb = fmi.callbacks(env, logger=self.chance(0.5), memory=False)
        good = fault >= 5
        logged = bool(cb.logger)
        location = None if self.chance(0.5) else b"file:///nowhere"
        args = (self.chance(0.2), self.chance(0.3))
        handle = fmi.fmi2Instantiate(
            name, kind, guid, location, None if fault == 4 else byref(cb), *args
        )
        log, fmi.log = fmi.log, []
        self.calls += 1
        self.functions["fmi2Instantiate"] += 1
        self.kinds[self.kind(good)] += 1
        self.statuses["instance" if handle else "NULL"] += 1
        self.digest.update(b"inst:%d;" % bool(handle))
        errors = [m for m in log if m[2] == ERROR]
        told = [m for m in errors if m[0] == env and "fmi2Instantiate" in m[4]]
        wanted = 0 if good or fault == 4 or not logged else 1
        if bool(handle) != good or len(errors) != wanted or len(told) != wanted:
            self.fail("fmi2Instantiate", None, f"fault {fault}: handle {handle}, log {log}")
        if handle:
            self.instances.append(Live(handle, env, name, Ref(), logged))

    def free(self, inst: Live) -> None:
        self.fmi.fmi2FreeInstance(inst.handle)
        self.instances.remove(inst)
        self.record("fmi2FreeInstance", None, OK, OK, "legal")

    # ---- argument makers ----

    def real_items(self, inst: Live, n: int) -> tuple[list[int], list[float], bool]:
        """Value references and values for fmi2SetReal, and whether all of them are settable."""
        vrs, values, good = [], [], True
        params = self.profiles[inst.ref.profile]
        for _ in range(n):
            r = self.rng.randrange(10)
            if r == 0:
                vrs.append(self.pick(UNKNOWN_VRS))
                values.append(0.0)
                good = False
                continue
            v = self.pick(self.vars)
            vrs.append(v.vr)
            if v.causality == "output":
                values.append(self.pick(BAD_VALUES + (0.0, 1.0)))  # outputs are never settable
                good = False
            elif r == 1:
                values.append(self.pick(BAD_VALUES + (v.min - 1.0, v.max + 1.0)))
                good = False
            elif v.causality == "input":
                values.append(self.pick([v.min, v.max, self.rng.uniform(v.min, v.max)]))
            elif v.name in DYNAMIC_PARAMETERS:
                values.append(self.rng.uniform(v.min, v.max))
            elif v.name == "v0":
                values.append(self.rng.uniform(0.0, v.max))
            else:
                values.append(params.get(v.name, v.start))
            if v.causality == "parameter" and inst.ref.state == "stepComplete":
                good = False  # parameters are fixed after initialization
        return vrs, values, good

    def vr_array(self, n: int) -> tuple[ctypes.Array | None, bool]:
        """n value references (known ones, unknown ones) or NULL; whether all are known Reals."""
        if n > 0 and self.chance(0.1):
            return None, False
        vrs = [self.some_vr() for _ in range(n)]
        known = {v.vr for v in self.vars}
        return uints(vrs), all(vr in known for vr in vrs)

    def some_vr(self) -> int:
        if self.chance(0.8):
            return self.pick(self.vars).vr
        return self.pick(UNKNOWN_VRS + tuple(b.vr for b in self.booleans))  # not Real

    # ---- the calls ----

    def call(self, inst: Live, fn: str) -> None:
        """One call of `fn` on `inst` with random arguments, predicted and checked."""
        getattr(self, "do_" + fn[4:])(inst, fn, inst.ref.state in LEGAL[fn])

    def plain(self, inst: Live, fn: str, legal: bool, new: Ref | None = None) -> None:
        status = getattr(self.fmi, fn)(inst.handle)
        self.record(fn, inst, OK if legal else ERROR, status, "legal" if legal else "illegal")
        if legal and new is not None:
            inst.ref = new

    def do_EnterInitializationMode(self, inst, fn, legal):
        self.plain(inst, fn, legal, replace(inst.ref, state="initializationMode"))

    def do_ExitInitializationMode(self, inst, fn, legal):
        legal = legal and inst.ref.profile != "inconsistent"
        self.plain(inst, fn, legal, replace(inst.ref, state="stepComplete", t=inst.ref.start))

    def do_Terminate(self, inst, fn, legal):
        self.plain(inst, fn, legal, replace(inst.ref, state="terminated"))

    def do_Reset(self, inst, fn, legal):
        self.plain(inst, fn, legal, Ref())

    def do_CancelStep(self, inst, fn, legal):
        self.plain(inst, fn, False)

    def do_SetDebugLogging(self, inst, fn, legal):
        names = [b"logAll", b"logEvents", b"logStatusError", b"logStatusWarning", b"logNope", None]
        n = self.rng.randrange(3)
        chosen = [self.pick(names) for _ in range(n)]
        good = all(c is not None and c != b"logNope" for c in chosen)
        array = (c_char_p * max(n, 1))(*chosen)
        if n > 0 and self.chance(0.1):
            array, good = None, False
        status = self.fmi.fmi2SetDebugLogging(inst.handle, self.rng.randrange(2), n, array)
        self.record(fn, inst, OK if legal and good else ERROR, status, self.kind(legal and good))

    def kind(self, legal: bool) -> str:
        return "legal" if legal else "illegal"

    def do_SetupExperiment(self, inst, fn, legal):
        start = self.pick(START_TIMES)
        defined = self.chance(0.5)
        stop = self.pick([start + 1.0, start + 0.05, start, start - 1.0, math.nan, math.inf])
        good = math.isfinite(start) and (not defined or (math.isfinite(stop) and stop >= start))
        status = self.fmi.fmi2SetupExperiment(
            inst.handle, self.rng.randrange(2), 1e-6, start, int(defined), stop
        )
        legal = legal and good
        self.record(fn, inst, OK if legal else ERROR, status, self.kind(legal), f"{start} {stop}")
        if legal:
            inst.ref = replace(inst.ref, start=start, stop=stop if defined else None)

    def do_GetReal(self, inst, fn, legal):
        n = self.pick([0, 1, 3, 8])
        vrs, known = self.vr_array(n)
        values = None if n > 0 and self.chance(0.1) else doubles([0.0] * n)
        good = n == 0 or (vrs is not None and values is not None and known)
        if inst.ref.state == "initializationMode" and inst.ref.profile == "inconsistent":
            good = False  # the initial state is computed from parameters that are refused
        status = self.fmi.fmi2GetReal(inst.handle, vrs, n, values)
        self.record(fn, inst, OK if legal and good else ERROR, status, self.kind(legal and good))
        if status == OK and values is not None:
            self.digest.update(struct.pack(f"{n}d", *values[:n]))

    def do_SetReal(self, inst, fn, legal):
        if self.chance(0.15):  # switch the whole parameter profile
            target = self.pick(["default", "default", "inconsistent"])
            items = self.profiles[target]
            vrs = [self.by_name[k].vr for k in items]
            values, good = list(items.values()), inst.ref.state != "stepComplete"
        else:
            target = None
            vrs, values, good = self.real_items(inst, self.pick([0, 1, 2, 4]))
        n = len(vrs)
        vr_arg, value_arg = uints(vrs), doubles(values)
        if n > 0 and self.chance(0.08):
            good = False
            if self.chance(0.5):
                vr_arg = None
            else:
                value_arg = None
        legal = legal and good
        status = self.fmi.fmi2SetReal(inst.handle, vr_arg, n, value_arg)
        self.record(fn, inst, OK if legal else ERROR, status, self.kind(legal), f"{target}")
        if legal and target is not None:
            inst.ref = replace(inst.ref, profile=target)

    def no_such_type(self, inst, fn, legal, ctype):
        n = self.pick([0, 0, 1, 2])
        vrs, _ = self.vr_array(n)
        values = None if self.chance(0.2) else (ctype * max(n, 1))()
        legal = legal and n == 0  # the FMU has no Integer, Boolean or String variables
        status = getattr(self.fmi, fn)(inst.handle, vrs, n, values)
        self.record(fn, inst, OK if legal else ERROR, status, self.kind(legal))

    def do_GetInteger(self, inst, fn, legal):
        self.no_such_type(inst, fn, legal, c_int)

    do_SetInteger = do_GetInteger

    def do_GetBoolean(self, inst, fn, legal):
        """The Boolean parameters (abs_enabled), other value references, NULL arrays."""
        n = self.pick([0, 1, 1, 2])
        picks = [
            self.pick(self.booleans).vr if self.chance(0.7) else self.some_vr() for _ in range(n)
        ]
        vrs = None if n > 0 and self.chance(0.1) else uints(picks)
        values = None if n > 0 and self.chance(0.1) else (c_int * max(n, 1))(*([1] * n))
        boolean = {b.vr for b in self.booleans}
        good = n == 0 or (vrs is not None and values is not None and set(picks) <= boolean)
        if fn == "fmi2SetBoolean" and n > 0 and inst.ref.state == "stepComplete":
            good = False  # the Booleans are parameters: fixed after initialization
        status = getattr(self.fmi, fn)(inst.handle, vrs, n, values)
        self.record(fn, inst, OK if legal and good else ERROR, status, self.kind(legal and good))

    do_SetBoolean = do_GetBoolean

    def do_GetString(self, inst, fn, legal):
        self.no_such_type(inst, fn, legal, c_char_p)

    do_SetString = do_GetString

    def do_GetFMUstate(self, inst, fn, legal):
        r = self.rng.randrange(6)
        if r == 0:
            status = self.fmi.fmi2GetFMUstate(inst.handle, None)
            self.record(fn, inst, ERROR, status, "illegal", "NULL")
            return
        reuse = bool(self.snaps) and (r == 1 or len(self.snaps) >= MAX_SNAPSHOTS)
        snap = self.pick(self.snaps) if reuse else Snap(c_void_p(), inst.ref)
        status = self.fmi.fmi2GetFMUstate(inst.handle, byref(snap.ptr))
        self.record(fn, inst, OK, status, "legal")
        if status == OK:
            snap.ref = inst.ref
            if not reuse:
                self.snaps.append(snap)

    def do_SetFMUstate(self, inst, fn, legal):
        if not self.snaps or self.chance(0.1):
            status = self.fmi.fmi2SetFMUstate(inst.handle, None)
            self.record(fn, inst, ERROR, status, "illegal", "NULL")
            return
        snap = self.pick(self.snaps)
        status = self.fmi.fmi2SetFMUstate(inst.handle, snap.ptr)
        self.record(fn, inst, OK, status, "legal")
        inst.ref = snap.ref

    def do_FreeFMUstate(self, inst, fn, legal):
        r = self.rng.randrange(5)
        if r == 0 or not self.snaps:
            arg = None if r == 0 else byref(c_void_p())  # NULL, or a pointer to NULL (no-op)
            status = self.fmi.fmi2FreeFMUstate(inst.handle, arg)
            self.record(fn, inst, ERROR if r == 0 else OK, status, self.kind(r != 0))
            return
        snap = self.pick(self.snaps)
        status = self.fmi.fmi2FreeFMUstate(inst.handle, byref(snap.ptr))
        self.record(fn, inst, OK, status, "legal")
        if snap.ptr.value is not None:
            self.fail(fn, inst, "did not set the freed state's pointer to NULL")
        self.snaps.remove(snap)

    def some_snap(self) -> Snap | None:
        return None if not self.snaps or self.chance(0.1) else self.pick(self.snaps)

    def do_SerializedFMUstateSize(self, inst, fn, legal):
        snap = self.some_snap()
        size = None if self.chance(0.1) else c_size_t()
        good = snap is not None and size is not None
        status = self.fmi.fmi2SerializedFMUstateSize(
            inst.handle, snap and snap.ptr, None if size is None else byref(size)
        )
        self.record(fn, inst, OK if good else ERROR, status, self.kind(good))
        if status == OK and size is not None:
            if self.serial_size not in (None, size.value):
                self.fail(fn, inst, f"the size changed to {size.value}")
            self.serial_size = size.value

    def do_SerializeFMUstate(self, inst, fn, legal):
        if self.serial_size is None or not self.snaps:
            return self.do_SerializedFMUstateSize(inst, "fmi2SerializedFMUstateSize", legal)
        snap = self.some_snap()
        full = self.serial_size
        size = self.pick([full, full, full + 16, full - 1, 0])
        buf = None if self.chance(0.1) else ctypes.create_string_buffer(max(size, 1))
        good = snap is not None and buf is not None and size >= full
        status = self.fmi.fmi2SerializeFMUstate(inst.handle, snap and snap.ptr, buf, size)
        self.record(fn, inst, OK if good else ERROR, status, self.kind(good))
        if status == OK and good:
            self.blobs.append((buf.raw[:full], snap.ref))
            if len(self.blobs) > MAX_BLOBS:
                self.blobs.pop(0)

    def do_DeSerializeFMUstate(self, inst, fn, legal):
        if not self.blobs:
            return self.do_SerializeFMUstate(inst, "fmi2SerializeFMUstate", legal)
        blob, ref = self.poison if self.chance(0.3) else self.pick(self.blobs)
        data, good = bytearray(blob), True
        r = self.rng.randrange(8)
        if r == 0:
            data, good = data[: self.pick([0, 1, 63, len(data) // 2, len(data) - 1])], False
        elif r == 1:
            data, good = data + b"\0", False
        elif r in (2, 3):
            at = self.pick([0, 7, 8, 47, 48, 56, 64, self.rng.randrange(len(data))])
            data[at] ^= 1 << self.rng.randrange(8)  # wrong magic, GUID, size, checksum, body
            good = False
        buf = (ctypes.c_char * max(len(data), 1)).from_buffer_copy(bytes(data) or b"\0")
        if self.chance(0.05):
            buf, good = None, False
        reuse = bool(self.snaps) and (self.chance(0.3) or len(self.snaps) >= MAX_SNAPSHOTS)
        snap = self.pick(self.snaps) if reuse else Snap(c_void_p(), ref)
        target = None if self.chance(0.05) else byref(snap.ptr)
        good = good and target is not None
        status = self.fmi.fmi2DeSerializeFMUstate(inst.handle, buf, len(data), target)
        self.record(fn, inst, OK if good else ERROR, status, self.kind(good), f"corruption {r}")
        if status == OK:
            snap.ref = ref
            if not reuse:
                self.snaps.append(snap)

    def do_GetDirectionalDerivative(self, inst, fn, legal):
        n = self.pick([0, 1, 2])
        unknown, _ = self.vr_array(n)
        known, _ = self.vr_array(n)
        dv = None if self.chance(0.2) else doubles([self.pick(BAD_VALUES + (1.0,))] * n)
        out = None if self.chance(0.2) else doubles([0.0] * n)
        status = self.fmi.fmi2GetDirectionalDerivative(inst.handle, unknown, n, known, n, dv, out)
        self.record(fn, inst, ERROR, status, "illegal")

    def derivatives(self, inst, fn, legal):
        n = self.pick([0, 0, 1, 3])
        vrs, _ = self.vr_array(n)
        order = None if self.chance(0.2) else (c_int * max(n, 1))(*([1] * n))
        values = None if self.chance(0.2) else doubles([self.pick(BAD_VALUES + (1.0,))] * n)
        legal = legal and n == 0  # no input interpolation, no output derivatives
        status = getattr(self.fmi, fn)(inst.handle, vrs, n, order, values)
        self.record(fn, inst, OK if legal else ERROR, status, self.kind(legal))

    do_SetRealInputDerivatives = do_GetRealOutputDerivatives = derivatives

    def do_DoStep(self, inst, fn, legal):
        ref = inst.ref
        t = ref.t
        unstable = ref.profile == "unstable"
        if self.chance(0.75):
            h = self.pick(GOOD_STEPS)
        else:
            h = self.pick(BAD_STEPS)
        point = t if self.chance(0.8) else self.pick([t + 1.0, t - 0.5, ref.start, math.nan, 0.0])
        slack = 1e-9 * (1.0 + abs(t))
        good = (
            math.isfinite(h)
            and 0.0 < h <= INTERNAL_STEP_LIMIT
            and abs(point - t) <= slack
            and not (ref.stop is not None and t + h > ref.stop + slack)
        )
        status = self.fmi.fmi2DoStep(inst.handle, point, h, self.rng.randrange(2))
        if legal and math.isfinite(h) and h > INTERNAL_STEP_LIMIT:
            # too long: fmi2Discard, nothing computed (checked before the point and stop time)
            self.record(fn, inst, DISCARD, status, "discarded", f"{point} {h}")
            return
        legal = legal and good
        if legal and unstable:  # a legal step whose solution diverges: the error state
            self.record(fn, inst, ERROR, status, "diverged", f"{point} {h}")
            inst.ref = replace(ref, state="error", t=t + h)
            return
        self.record(fn, inst, OK if legal else ERROR, status, self.kind(legal), f"{point} {h}")
        if legal:
            inst.ref = replace(ref, t=t + h)

    def status_call(self, inst, fn, legal, ctype, provided: int, check=None):
        kind = self.pick([0, 1, 2, 3, 99, -1])
        value = None if self.chance(0.1) else ctype()
        legal = legal and value is not None
        expected = (OK if kind == provided else DISCARD) if legal else ERROR
        status = getattr(self.fmi, fn)(inst.handle, kind, None if value is None else byref(value))
        self.record(fn, inst, expected, status, self.kind(legal), f"kind {kind}")
        if status == OK and check is not None and value.value != check(inst):
            self.fail(fn, inst, f"kind {kind} answered {value.value}")

    def do_GetStatus(self, inst, fn, legal):
        self.status_call(inst, fn, legal, c_int, 0, lambda i: OK)

    def do_GetRealStatus(self, inst, fn, legal):
        self.status_call(inst, fn, legal, c_double, LAST_SUCCESSFUL_TIME, lambda i: i.ref.t)

    def do_GetBooleanStatus(self, inst, fn, legal):
        self.status_call(inst, fn, legal, c_int, TERMINATED_KIND, lambda i: 0)

    def do_GetIntegerStatus(self, inst, fn, legal):
        self.status_call(inst, fn, legal, c_int, -2)  # no integer status kind exists

    def do_GetStringStatus(self, inst, fn, legal):
        self.status_call(inst, fn, legal, c_char_p, -2)  # never pending: nothing to describe

    # ---- the run ----

    WEIGHTS = {
        "fmi2DoStep": 14,
        "fmi2SetReal": 8,
        "fmi2GetReal": 6,
        "fmi2EnterInitializationMode": 4,
        "fmi2ExitInitializationMode": 4,
        "fmi2SetupExperiment": 3,
        "fmi2GetFMUstate": 3,
        "fmi2SetFMUstate": 3,
        "fmi2DeSerializeFMUstate": 3,
        "fmi2SerializeFMUstate": 2,
        "fmi2Terminate": 1,
        "fmi2Reset": 2,
    }

    def run(self, calls: int) -> dict:
        """Makes at least `calls` calls and returns the summary."""
        fns = sorted(LEGAL)
        cum, total = [], 0
        for fn in fns:
            total += self.WEIGHTS.get(fn, 1)
            cum.append(total)
        while self.calls < calls:
            r = self.rng.random()
            if not self.instances or r < 0.004:
                self.instantiate()
                continue
            inst = self.pick(self.instances)
            if r < 0.006:
                self.free(inst)
                if self.chance(0.5):
                    self.instantiate()
            elif r < 0.008:
                self.null_component()
            elif r < 0.009:
                self.platform()
            else:
                self.states[inst.ref.state] += 1
                self.call(inst, self.rng.choices(fns, cum_weights=cum)[0])
        self.cleanup()
        return self.summary(calls)

    def null_component(self) -> None:
        """A call with a NULL instance: fmi2Error and no message (there is no logger)."""
        fn = self.pick(["fmi2DoStep", "fmi2Reset", "fmi2GetReal", "fmi2Terminate"])
        f = getattr(self.fmi, fn)
        if fn == "fmi2DoStep":
            status = f(None, 0.0, 0.01, 0)
        elif fn == "fmi2GetReal":
            status = f(None, uints([100]), 1, doubles([0.0]))
        else:
            status = f(None)
        self.record(fn, None, ERROR, status, "illegal", "NULL instance")
        self.fmi.fmi2FreeInstance(None)
        self.record("fmi2FreeInstance", None, OK, OK, "legal", "NULL instance")

    def platform(self) -> None:
        for fn, want in (("fmi2GetTypesPlatform", b"default"), ("fmi2GetVersion", b"2.0")):
            got = getattr(self.fmi, fn)()
            self.record(fn, None, OK, OK if got == want else ERROR, "legal", repr(got))

    def cleanup(self) -> None:
        """Frees every snapshot and instance (no leaks across runs in one process)."""
        if self.snaps and not self.instances:
            self.instances.append(Live(self.fmi.instantiate(b"cleanup"), 0, b"cleanup", Ref()))
        for snap in self.snaps:
            self.fmi.fmi2FreeFMUstate(self.instances[0].handle, byref(snap.ptr))
        for inst in self.instances:
            self.fmi.fmi2FreeInstance(inst.handle)
        self.snaps, self.instances = [], []
        self.fmi.log = []

    def summary(self, requested: int) -> dict:
        return {
            "seed": self.seed,
            "requested": requested,
            "calls": self.calls,
            "legal": self.kinds["legal"],
            "illegal": self.kinds["illegal"],
            "diverged": self.kinds["diverged"],
            "mismatches": self.mismatches,
            "statuses": dict(sorted(self.statuses.items())),
            "states": {s: self.states[s] for s in STATES},
            "functions": dict(sorted(self.functions.items())),
            "digest": self.digest.hexdigest(),
            "examples": self.examples,
        }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--so", type=Path, required=True, help="binaries/linux64/VehiclePlant.so")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--calls", type=int, default=100_000)
    args = parser.parse_args(argv)
    if not args.so.is_file():
        parser.error(f"{args.so}: no such binary")
    unzipped = args.so.resolve().parents[2]
    guid, variables = read_variables(unzipped)
    summary = Fuzzer(Fmi2(args.so, guid), variables, args.seed).run(args.calls)
    print(json.dumps(summary, indent=1))
    return 1 if summary["mismatches"] else 0


if __name__ == "__main__":
    sys.exit(main())
