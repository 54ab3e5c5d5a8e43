"""Raw ctypes binding of the plant FMU's FMI 2.0 Co-Simulation API, for the rule and fuzz tests.

Loads the shared library with ctypes.CDLL (not fmpy's FMU2Slave) so that NULL and odd arguments
reach the FMU unchanged; the logger records every message with the componentEnvironment it got;
memory comes straight from libc's calloc/free. `LEGAL` is the FMI 2.0 state table (standard
sec. 4.2.4) for the states this FMU can reach, written from the standard, not from the wrapper.
"""

from __future__ import annotations

import ctypes
import struct
from collections.abc import Iterable
from ctypes import (
    CFUNCTYPE,
    POINTER,
    Structure,
    c_char,
    c_char_p,
    c_double,
    c_int,
    c_size_t,
    c_uint,
    c_void_p,
)
from dataclasses import dataclass
from pathlib import Path

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
MODEL_EXCHANGE, CO_SIMULATION = 0, 1
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED_KIND = range(4)

STATES = ("instantiated", "initializationMode", "stepComplete", "terminated", "error")
_ALL = frozenset(STATES)
_AFTER_INIT = frozenset({"initializationMode", "stepComplete", "terminated", "error"})
_SETTABLE = frozenset({"instantiated", "initializationMode", "stepComplete"})

# Where each function may be called (FMI 2.0 sec. 4.2.4, Co-Simulation state table).
LEGAL: dict[str, frozenset[str]] = {
    "fmi2SetDebugLogging": _ALL,
    "fmi2SetupExperiment": frozenset({"instantiated"}),
    "fmi2EnterInitializationMode": frozenset({"instantiated"}),
    "fmi2ExitInitializationMode": frozenset({"initializationMode"}),
    "fmi2Terminate": frozenset({"stepComplete"}),
    "fmi2Reset": _ALL,
    "fmi2GetReal": _AFTER_INIT,
    "fmi2GetInteger": _AFTER_INIT,
    "fmi2GetBoolean": _AFTER_INIT,
    "fmi2GetString": _AFTER_INIT,
    "fmi2SetReal": _SETTABLE,
    "fmi2SetInteger": _SETTABLE,
    "fmi2SetBoolean": _SETTABLE,
    "fmi2SetString": _SETTABLE,
    "fmi2GetFMUstate": _ALL,
    "fmi2SetFMUstate": _ALL,
    "fmi2FreeFMUstate": _ALL,
    "fmi2SerializedFMUstateSize": _ALL,
    "fmi2SerializeFMUstate": _ALL,
    "fmi2DeSerializeFMUstate": _ALL,
    # providesDirectionalDerivative="false" and no asynchronous step: never succeed.
    "fmi2GetDirectionalDerivative": frozenset(),
    "fmi2CancelStep": frozenset(),
    "fmi2SetRealInputDerivatives": _SETTABLE,
    "fmi2GetRealOutputDerivatives": frozenset({"stepComplete", "terminated", "error"}),
    "fmi2DoStep": frozenset({"stepComplete"}),
    "fmi2GetStatus": frozenset({"stepComplete", "terminated"}),
    "fmi2GetRealStatus": frozenset({"stepComplete", "terminated"}),
    "fmi2GetIntegerStatus": frozenset({"stepComplete", "terminated"}),
    "fmi2GetBooleanStatus": frozenset({"stepComplete", "terminated"}),
    "fmi2GetStringStatus": frozenset({"stepComplete", "terminated"}),
}

LOGGER = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)
ALLOCATE = CFUNCTYPE(c_void_p, c_size_t, c_size_t)
FREE = CFUNCTYPE(None, c_void_p)
STEP_FINISHED = CFUNCTYPE(None, c_void_p, c_int)


class CallbackFunctions(Structure):
    """fmi2CallbackFunctions."""

    _fields_ = [
        ("logger", LOGGER),
        ("allocateMemory", ALLOCATE),
        ("freeMemory", FREE),
        ("stepFinished", STEP_FINISHED),
        ("componentEnvironment", c_void_p),
    ]


_C = c_void_p  # fmi2Component
_VR = POINTER(c_uint)
_R = POINTER(c_double)
_I = POINTER(c_int)
_S = POINTER(c_char_p)
_BYTES = POINTER(c_char)
_STATE_PTR = POINTER(c_void_p)

SIGNATURES: dict[str, tuple[object, list[object]]] = {
    "fmi2GetTypesPlatform": (c_char_p, []),
    "fmi2GetVersion": (c_char_p, []),
    "fmi2SetDebugLogging": (c_int, [_C, c_int, c_size_t, _S]),
    "fmi2Instantiate": (
        c_void_p,
        [c_char_p, c_int, c_char_p, c_char_p, POINTER(CallbackFunctions), c_int, c_int],
    ),
    "fmi2FreeInstance": (None, [_C]),
    "fmi2SetupExperiment": (c_int, [_C, c_int, c_double, c_double, c_int, c_double]),
    "fmi2EnterInitializationMode": (c_int, [_C]),
    "fmi2ExitInitializationMode": (c_int, [_C]),
    "fmi2Terminate": (c_int, [_C]),
    "fmi2Reset": (c_int, [_C]),
    "fmi2GetReal": (c_int, [_C, _VR, c_size_t, _R]),
    "fmi2GetInteger": (c_int, [_C, _VR, c_size_t, _I]),
    "fmi2GetBoolean": (c_int, [_C, _VR, c_size_t, _I]),
    "fmi2GetString": (c_int, [_C, _VR, c_size_t, _S]),
    "fmi2SetReal": (c_int, [_C, _VR, c_size_t, _R]),
    "fmi2SetInteger": (c_int, [_C, _VR, c_size_t, _I]),
    "fmi2SetBoolean": (c_int, [_C, _VR, c_size_t, _I]),
    "fmi2SetString": (c_int, [_C, _VR, c_size_t, _S]),
    "fmi2GetFMUstate": (c_int, [_C, _STATE_PTR]),
    "fmi2SetFMUstate": (c_int, [_C, c_void_p]),
    "fmi2FreeFMUstate": (c_int, [_C, _STATE_PTR]),
    "fmi2SerializedFMUstateSize": (c_int, [_C, c_void_p, POINTER(c_size_t)]),
    "fmi2SerializeFMUstate": (c_int, [_C, c_void_p, _BYTES, c_size_t]),
    "fmi2DeSerializeFMUstate": (c_int, [_C, _BYTES, c_size_t, _STATE_PTR]),
    "fmi2GetDirectionalDerivative": (c_int, [_C, _VR, c_size_t, _VR, c_size_t, _R, _R]),
    "fmi2SetRealInputDerivatives": (c_int, [_C, _VR, c_size_t, _I, _R]),
    "fmi2GetRealOutputDerivatives": (c_int, [_C, _VR, c_size_t, _I, _R]),
    "fmi2DoStep": (c_int, [_C, c_double, c_double, c_int]),
    "fmi2CancelStep": (c_int, [_C]),
    "fmi2GetStatus": (c_int, [_C, c_int, _I]),
    "fmi2GetRealStatus": (c_int, [_C, c_int, _R]),
    "fmi2GetIntegerStatus": (c_int, [_C, c_int, _I]),
    "fmi2GetBooleanStatus": (c_int, [_C, c_int, _I]),
    "fmi2GetStringStatus": (c_int, [_C, c_int, _S]),
}

# Each value in range, but together inconsistent: fmi2ExitInitializationMode refuses them.
INCONSISTENT = {"mass": 400.0, "unsprung_mass_front": 100.0}
# Every in-range parameter set the initialization accepts stays finite (the body, wheel-hop and
# tire-slip checks), so the error state is reached through a state whose speed is set to 1e300:
# the serialized bytes (layout documented in fmu_src/README.md: 8-byte magic, 40-byte GUID,
# 8-byte size, 8-byte FNV-1a checksum of the body that follows) with vx overwritten and the
# checksum recomputed, which the FMU accepts; its next step's drag is not finite.
MARKER_V0 = 12.345678901234567
POISON_VX = 1e300
_CHECKSUM_AT, _BODY_AT = 56, 64


def fnv1a(data: bytes) -> int:
    """64-bit FNV-1a over the 8-byte words of `data` (native byte order, the last len % 8 bytes
    one by one), the checksum of the FMU's serialized states (fmu_src/README.md)."""
    h = 14695981039346656037
    whole = len(data) - len(data) % 8
    for word in struct.unpack(f"={whole // 8}Q", data[:whole]):
        h = ((h ^ word) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    for b in data[whole:]:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def poisoned(blob: bytes) -> bytes:
    """A serialized state taken at v0 = MARKER_V0 with vx set to POISON_VX, checksum fixed: the
    marker's first occurrence in the body is the parameter v0, its second the state vx."""
    marker = struct.pack("<d", MARKER_V0)
    body = bytearray(blob[_BODY_AT:])
    at = body.index(marker, body.index(marker) + 1)
    body[at : at + 8] = struct.pack("<d", POISON_VX)
    return blob[:_CHECKSUM_AT] + struct.pack("<Q", fnv1a(bytes(body))) + bytes(body)


@dataclass(frozen=True)
class Variable:
    """One model variable of the modelDescription."""

    name: str
    vr: int
    causality: str
    start: float | None
    min: float
    max: float
    type: str = "Real"


def read_variables(unzipped: Path) -> tuple[str, dict[str, Variable]]:
    """The GUID and the variables (by name) of the extracted FMU's modelDescription.xml."""
    from fmpy import read_model_description

    md = read_model_description(str(unzipped))
    out = {}
    for v in md.modelVariables:
        out[v.name] = Variable(
            v.name,
            v.valueReference,
            v.causality,
            _start(v),
            float("-inf") if v.min is None else float(v.min),
            float("inf") if v.max is None else float(v.max),
            v.type,
        )
    return md.guid, out


def _start(v) -> float | None:
    """A start value as a float (Booleans 0.0 or 1.0)."""
    if v.start is None:
        return None
    if v.type == "Boolean":
        return 1.0 if v.start in (True, "true", "1") else 0.0
    return float(v.start)


def binary_path(unzipped: Path) -> Path:
    """The linux64 binary inside an extracted FMU."""
    return unzipped / "binaries" / "linux64" / "VehiclePlant.so"


def uints(values: Iterable[int]) -> ctypes.Array:
    """A fmi2ValueReference array."""
    vals = list(values)
    return (c_uint * max(len(vals), 1))(*vals)


def doubles(values: Iterable[float]) -> ctypes.Array:
    """A fmi2Real array."""
    vals = list(values)
    return (c_double * max(len(vals), 1))(*vals)


class Fmi2:
    """The FMU's binary with typed fmi2 functions, one logger and libc memory callbacks.

    `log` collects (env, instance name, status, category, message) for every logged message;
    `callbacks(env)` gives a callbacks struct whose componentEnvironment is `env`.
    """

    def __init__(self, so_path: Path, guid: str):
        self.guid = guid.encode()
        self.lib = ctypes.CDLL(str(so_path))
        for name, (restype, argtypes) in SIGNATURES.items():
            fn = getattr(self.lib, name)
            fn.restype = restype
            fn.argtypes = argtypes
            setattr(self, name, fn)
        libc = ctypes.CDLL(None)
        self._calloc = ALLOCATE(ctypes.cast(libc.calloc, c_void_p).value)
        self._free = FREE(ctypes.cast(libc.free, c_void_p).value)
        self.log: list[tuple[int | None, str, int, str, str]] = []
        self._logger = LOGGER(self._record)

    def _record(self, env, name, status, category, message) -> None:
        def text(b: bytes | None) -> str:
            return "" if b is None else b.decode("utf-8", "surrogateescape")

        self.log.append((env, text(name), status, text(category), text(message)))

    def callbacks(
        self, env: int | None = None, logger: bool = True, memory: bool = True
    ) -> CallbackFunctions:
        """A callbacks struct (the FMU copies it); NULL logger or memory functions on request."""
        cb = CallbackFunctions()
        if logger:
            cb.logger = self._logger
        if memory:
            cb.allocateMemory = self._calloc
            cb.freeMemory = self._free
        cb.componentEnvironment = env
        return cb

    def instantiate(self, name: bytes = b"rules", env: int | None = None) -> int:
        """A fresh Co-Simulation instance with the right GUID (raises if the FMU refuses)."""
        c = self.fmi2Instantiate(
            name, CO_SIMULATION, self.guid, None, ctypes.byref(self.callbacks(env)), 0, 0
        )
        if not c:
            raise RuntimeError(f"fmi2Instantiate refused a well-formed call: {self.log[-1:]}")
        return c

    def set_reals(self, c: int, variables: dict[str, Variable], values: dict[str, float]) -> int:
        """fmi2SetReal of named values."""
        vrs = uints(variables[k].vr for k in values)
        return self.fmi2SetReal(c, vrs, len(values), doubles(values.values()))

    def get_real(self, c: int, vr: int) -> tuple[int, float]:
        """fmi2GetReal of one value reference: (status, value)."""
        out = doubles([0.0])
        return self.fmi2GetReal(c, uints([vr]), 1, out), out[0]

    def state_bytes(self, c: int) -> bytes:
        """The instance's current FMU state, serialized (raises if a call fails)."""
        state = c_void_p()
        size = c_size_t()
        try:
            if self.fmi2GetFMUstate(c, ctypes.byref(state)) != OK or (
                self.fmi2SerializedFMUstateSize(c, state, ctypes.byref(size)) != OK
            ):
                raise RuntimeError(f"getting the state failed: {self.log[-2:]}")
            buf = ctypes.create_string_buffer(size.value)
            if self.fmi2SerializeFMUstate(c, state, buf, size.value) != OK:
                raise RuntimeError(f"serializing the state failed: {self.log[-2:]}")
        finally:
            self.fmi2FreeFMUstate(c, ctypes.byref(state))
        return buf.raw

    def set_state_bytes(self, c: int, blob: bytes) -> None:
        """Deserializes `blob` and sets it as the instance's state (raises if a call fails)."""
        state = c_void_p()
        buf = (c_char * len(blob)).from_buffer_copy(blob)
        try:
            if self.fmi2DeSerializeFMUstate(c, buf, len(blob), ctypes.byref(state)) != OK or (
                self.fmi2SetFMUstate(c, state) != OK
            ):
                raise RuntimeError(f"setting the state failed: {self.log[-2:]}")
        finally:
            self.fmi2FreeFMUstate(c, ctypes.byref(state))

    def drive(
        self,
        c: int,
        state: str,
        variables: dict[str, Variable],
        start_time: float = 0.0,
    ) -> None:
        """Takes a fresh instance to `state` by legal calls; raises if any of them fails."""

        def ok(status: int, what: str) -> None:
            if status != OK:
                raise RuntimeError(f"{what} answered {status} driving to {state}: {self.log[-3:]}")

        if state == "instantiated":
            return
        if state == "error":
            ok(self.set_reals(c, variables, {"v0": MARKER_V0}), "fmi2SetReal")
        ok(self.fmi2SetupExperiment(c, 0, 0.0, start_time, 0, 0.0), "fmi2SetupExperiment")
        ok(self.fmi2EnterInitializationMode(c), "fmi2EnterInitializationMode")
        if state == "initializationMode":
            return
        ok(self.fmi2ExitInitializationMode(c), "fmi2ExitInitializationMode")
        if state == "error":
            self.set_state_bytes(c, poisoned(self.state_bytes(c)))
            if self.fmi2DoStep(c, start_time, 0.01, 1) != ERROR:
                raise RuntimeError("the state with vx = 1e300 did not give a non-finite step")
            return
        ok(self.fmi2DoStep(c, start_time, 0.01, 1), "fmi2DoStep")
        if state == "terminated":
            ok(self.fmi2Terminate(c), "fmi2Terminate")
