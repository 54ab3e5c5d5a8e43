"""The vehicle plant: the FMU stepped through fmpy's low-level `FMU2Slave` API.

The FMU is unzipped once per machine (by `models.fmu_build`), value-reference arrays and
value buffers are built once per instance, and a step costs one fmi2SetReal, one fmi2DoStep and
one fmi2GetReal. fmpy instantiates and sets up the FMU; the step makes those three calls through
the FMU's own functions in one foreign call (`fmu_src/host/vm_host_step.c`, built with the FMU),
on a ctypes structure filled once, so that ctypes converts nothing per step. Inputs and outputs
are typed frozen dataclasses; parameter sets (TOML files in `models/vehicles/`) and overrides
are applied by FMU parameter name.
Positions are the centre of gravity in the road frame (ISO 8855: x forward, y left, yaw
counter-clockwise); per-wheel tuples are ordered (FL, FR, RL, RR).
"""

from __future__ import annotations

import ctypes
import struct
import zipfile
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, fields
from functools import lru_cache
from pathlib import Path
from tempfile import mkdtemp
from types import MappingProxyType

from fmpy import calloc, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2FMUstate,
    fmi2StepFinishedTYPE,
)

from common.errors import UserError
from models.fmu_build import MODEL_IDENTIFIER, ensure_build
from models.vehicle_params import VehicleSet, load_vehicle_set

Wheels = tuple[float, float, float, float]
_WHEEL_SUFFIX = ("fl", "fr", "rl", "rr")


class FmuError(RuntimeError):
    """An FMI call failed; the message carries what the FMU logged."""


@dataclass(frozen=True)
class PlantInputs:
    """Actuator commands and road friction, held over one communication step."""

    steering_wheel_angle: float = 0.0  # rad, command to the steering actuator
    brake_decel: float = 0.0  # m/s^2 demand to the brake system, >= 0
    drive_torque: float = 0.0  # N m at the wheels of the driven axle(s)
    mu: Wheels = (1.0, 1.0, 1.0, 1.0)


@dataclass(frozen=True)
class PlantOutputs:
    """The plant's outputs at time t (see fmu_src/variables.csv for each one's definition)."""

    t: float
    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    yaw_rate: float
    ax: float
    ay: float
    roll: float
    roll_rate: float
    pitch: float
    pitch_rate: float
    heave: float
    side_slip: float
    speed: float
    distance: float
    road_wheel_angle: float
    steering_wheel_angle: float
    brake_decel_level: float
    wheel_speed: Wheels
    fz: Wheels
    slip_ratio: Wheels
    slip_angle: Wheels
    fx: Wheels
    fy: Wheels
    brake_torque: Wheels


_SCALARS = tuple(f.name for f in fields(PlantOutputs) if f.type == "float" and f.name != "t")
_PER_WHEEL = tuple(f.name for f in fields(PlantOutputs) if f.type == "Wheels")
_OUTPUT_NAMES = _SCALARS + tuple(f"{n}_{w}" for n in _PER_WHEEL for w in _WHEEL_SUFFIX)
_INPUT_NAMES = ("steering_wheel_angle_cmd", "brake_decel_demand", "drive_torque") + tuple(
    f"mu_{w}" for w in _WHEEL_SUFFIX
)
_POSE = ("x0", "y0", "yaw0", "v0")
# The bench starts the plant at rest unless told otherwise (the FMU's own start of v0 is a
# moving car, so that its default experiment shows motion).
_BENCH_DEFAULTS = {"v0": 0.0}


def _start_value(variable) -> float:
    """A parameter's start value as a float (Booleans as 0.0 or 1.0)."""
    if variable.type == "Boolean":
        return 1.0 if variable.start in (True, "true", "1") else 0.0
    return float(variable.start)


@dataclass(frozen=True)
class PlantState:
    """A serialized FMU state with the wrapper's time and outputs: restorable into any Plant
    instance of the same FMU build (and picklable)."""

    data: bytes
    time: float
    outputs: PlantOutputs


@lru_cache(maxsize=8)
def _description(unzipped: str):
    return read_model_description(unzipped)


@lru_cache(maxsize=8)
def _extract(fmu_path: str, mtime: float) -> str:
    target = mkdtemp(prefix="plant-fmu-")
    with zipfile.ZipFile(fmu_path) as archive:
        archive.extractall(target)
    return target


def _unzipped_dir(fmu_path: Path) -> str:
    """The FMU's extracted folder: the build cache's own copy, or a one-time extraction."""
    cached = fmu_path.with_suffix("")
    if (cached / "modelDescription.xml").is_file() and cached.parent.parent.name == "fmu":
        return str(cached)
    return _extract(str(fmu_path.resolve()), fmu_path.stat().st_mtime)


def _compile_make_outputs():
    """A PlantOutputs constructor from (t, a buffer of doubles in _OUTPUT_NAMES order) that
    unpacks the buffer into locals in one call and fills the frozen instance's __dict__ in one go:
    the dataclass __init__ costs ~6 us per step, this ~2 us."""
    n = len(_SCALARS)
    names = [f"v{i}" for i in range(len(_OUTPUT_NAMES))]
    scalars = ", ".join(f"{name!r}: {names[i]}" for i, name in enumerate(_SCALARS))
    wheels = ", ".join(
        f"{name!r}: ({', '.join(names[n + 4 * j : n + 4 * j + 4])})"
        for j, name in enumerate(_PER_WHEEL)
    )
    source = (
        "def make(t, buffer):\n"
        f"    {', '.join(names)}, = unpack_from(buffer)\n"
        "    o = new(PlantOutputs)\n"
        f"    setattr_(o, '__dict__', {{'t': t, {scalars}, {wheels}}})\n"
        "    return o\n"
    )
    namespace = {
        "new": object.__new__,
        "setattr_": object.__setattr__,
        "PlantOutputs": PlantOutputs,
        "unpack_from": struct.Struct(f"={len(_OUTPUT_NAMES)}d").unpack_from,
    }
    exec(source, namespace)
    return namespace["make"]


_make_outputs = _compile_make_outputs()
_pack_inputs = struct.Struct(f"={len(_INPUT_NAMES)}d").pack_into


class _HostStep(ctypes.Structure):
    """`VmHostStep` of fmu_src/host/vm_host_step.c: the three FMI functions, the instance, the
    value references and buffers of one step, and its t and h."""

    _fields_ = [
        ("set_real", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("component", ctypes.c_void_p),
        ("in_vr", ctypes.c_void_p),
        ("n_in", ctypes.c_size_t),
        ("inputs", ctypes.c_void_p),
        ("out_vr", ctypes.c_void_p),
        ("n_out", ctypes.c_size_t),
        ("outputs", ctypes.c_void_p),
        ("t", ctypes.c_double),
        ("h", ctypes.c_double),
    ]


def _address(function) -> int:
    """The C address of a ctypes function (for the host-step structure)."""
    return ctypes.cast(function, ctypes.c_void_p).value


@lru_cache(maxsize=1)
def _host_step_function():
    """vm_host_step of the build of the current sources (built with the FMU), argtype-free."""
    function = ctypes.CDLL(str(ensure_build().host_step)).vm_host_step
    function.restype = ctypes.c_int
    return function


class Plant:
    """One plant instance. `vehicle` is a shipped set name, a TOML path or a VehicleSet;
    `parameters` override single FMU parameters; x0, y0, yaw0, v0 set the initial CG pose and
    forward speed (None keeps the value from the set or the FMU's default)."""

    def __init__(
        self,
        fmu_path: Path | str | None = None,
        vehicle: str | Path | VehicleSet = "sedan",
        parameters: Mapping[str, float] | None = None,
        x0: float | None = None,
        y0: float | None = None,
        yaw0: float | None = None,
        v0: float | None = None,
        instance_name: str = "plant",
    ) -> None:
        path = Path(fmu_path) if fmu_path is not None else ensure_build().fmu
        if not path.is_file():
            raise UserError(f"plant FMU {path} does not exist")
        self._unzipped = _unzipped_dir(path)
        md = _description(self._unzipped)
        variables = {v.name: v for v in md.modelVariables}
        self._param_vr = {
            n: v.valueReference for n, v in variables.items() if v.causality == "parameter"
        }
        self._booleans = frozenset(n for n in self._param_vr if variables[n].type == "Boolean")
        self._defaults = {n: _start_value(variables[n]) for n in self._param_vr}
        self._defaults.update(_BENCH_DEFAULTS)
        self._messages: deque[str] = deque(maxlen=20)
        self._fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self._unzipped,
            modelIdentifier=MODEL_IDENTIFIER,
            instanceName=instance_name,
        )
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._on_log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks.stepFinished = fmi2StepFinishedTYPE()
        self._fmu.instantiate(callbacks=self._callbacks)
        f = self._fmu._functions
        self._c = self._fmu.component
        self._set_real = f["fmi2SetReal"]
        self._get_real = f["fmi2GetReal"]
        self._in_vr = (ctypes.c_uint * 7)(*(variables[n].valueReference for n in _INPUT_NAMES))
        self._in_val = (ctypes.c_double * 7)()
        n_out = len(_OUTPUT_NAMES)
        self._n_out = n_out
        self._out_vr = (ctypes.c_uint * n_out)(
            *(variables[n].valueReference for n in _OUTPUT_NAMES)
        )
        self._out_val = (ctypes.c_double * n_out)()
        self._bind_step_calls()
        self._state_buffer = fmi2FMUstate()
        self._closed = False
        self._vehicle_set = self._load(vehicle)
        self._overrides: dict[str, float] = {}
        self._pose: dict[str, float] = {}
        self._start(parameters, dict(x0=x0, y0=y0, yaw0=yaw0, v0=v0))

    # ---- setup ----

    def _bind_step_calls(self) -> None:
        """The one-call step: fmi2SetReal, fmi2DoStep and fmi2GetReal of this instance with its
        input and output buffers, in a structure the step only updates t and h of."""
        dll = self._fmu.dll
        self._job = _HostStep(
            set_real=_address(dll["fmi2SetReal"]),
            do_step=_address(dll["fmi2DoStep"]),
            get_real=_address(dll["fmi2GetReal"]),
            component=self._c,
            in_vr=ctypes.cast(self._in_vr, ctypes.c_void_p),
            n_in=len(_INPUT_NAMES),
            inputs=ctypes.cast(self._in_val, ctypes.c_void_p),
            out_vr=ctypes.cast(self._out_vr, ctypes.c_void_p),
            n_out=self._n_out,
            outputs=ctypes.cast(self._out_val, ctypes.c_void_p),
        )
        self._job_ref = ctypes.byref(self._job)
        self._host_step = _host_step_function()

    def _on_log(self, env, instance, status, category, message) -> None:
        self._messages.append(message.decode("utf-8", "replace") if message else "")

    def _check(self, status: int, what: str) -> None:
        if status > 1:
            detail = "; ".join(self._messages) or "no message logged"
            self._messages.clear()
            raise FmuError(f"{what} failed (fmi2 status {status}): {detail}")

    @staticmethod
    def _load(vehicle: str | Path | VehicleSet) -> VehicleSet:
        return vehicle if isinstance(vehicle, VehicleSet) else load_vehicle_set(vehicle)

    def _start(self, parameters: Mapping[str, float] | None, pose: dict[str, float | None]) -> None:
        if parameters is not None:
            self._overrides = {k: float(v) for k, v in parameters.items()}
        self._pose.update({k: float(v) for k, v in pose.items() if v is not None})
        for key in self._vehicle_set.parameters:
            if key not in self._param_vr:
                raise UserError(
                    f"{self._vehicle_set.path}: parameters.{key} is not a plant parameter"
                )
        for key in self._overrides:
            if key not in self._param_vr:
                raise UserError(
                    f"plant parameter {key!r} does not exist; see fmu_src/variables.csv"
                )
        applied = dict(self._defaults)
        applied.update(self._vehicle_set.parameters)
        applied.update(self._overrides)
        applied.update(self._pose)
        for key in self._booleans:
            if applied[key] not in (0.0, 1.0):
                raise UserError(f"plant parameter {key} = {applied[key]:g} must be 0 or 1 (off/on)")
        names = [n for n in applied if n not in self._booleans]
        flags = sorted(self._booleans)
        vrs = (ctypes.c_uint * len(names))(*(self._param_vr[n] for n in names))
        vals = (ctypes.c_double * len(names))(*(applied[n] for n in names))
        flag_vrs = (ctypes.c_uint * len(flags))(*(self._param_vr[n] for n in flags))
        flag_vals = (ctypes.c_int * len(flags))(*(int(applied[n]) for n in flags))
        self._messages.clear()
        try:
            self._check(self._set_real(self._c, vrs, len(names), vals), "setting the parameters")
            self._check(
                self._fmu.fmi2SetBoolean(self._c, flag_vrs, len(flags), flag_vals),
                "setting the parameters",
            )
            self._check(self._fmu.fmi2SetupExperiment(self._c, 0, 0.0, 0.0, 0, 0.0), "setup")
            self._check(self._fmu.fmi2EnterInitializationMode(self._c), "initialization")
            self._check(self._fmu.fmi2ExitInitializationMode(self._c), "initialization")
        except FmuError as exc:
            raise UserError(
                f"vehicle {self._vehicle_set.name!r}: the plant refused its parameters: {exc}"
            ) from exc
        self._vehicle = MappingProxyType(applied)
        self._time = 0.0
        self._outputs = self._read_outputs()

    def _read_outputs(self) -> PlantOutputs:
        self._check(
            self._get_real(self._c, self._out_vr, self._n_out, self._out_val), "fmi2GetReal"
        )
        return _make_outputs(self._time, self._out_val)

    # ---- running ----

    @property
    def vehicle(self) -> Mapping[str, float]:
        """Every FMU parameter as applied in this run (incl. length, width, cg_to_front)."""
        return self._vehicle

    @property
    def vehicle_name(self) -> str:
        return self._vehicle_set.name

    @property
    def outputs(self) -> PlantOutputs:
        return self._outputs

    @property
    def time(self) -> float:
        return self._time

    def step(self, inputs: PlantInputs, h: float) -> PlantOutputs:
        """Holds `inputs` over [t, t+h] and returns the outputs at t+h."""
        _pack_inputs(
            self._in_val,
            0,
            inputs.steering_wheel_angle,
            inputs.brake_decel,
            inputs.drive_torque,
            *inputs.mu,
        )
        job = self._job
        job.t = self._time
        job.h = h
        failed = self._host_step(self._job_ref)
        if failed:
            what = (
                f"setting the inputs {inputs}",
                f"fmi2DoStep at t = {self._time}",
                "fmi2GetReal",
            )
            self._check(3, what[failed - 1])
        self._time += h
        out = self._outputs = _make_outputs(self._time, self._out_val)
        return out

    def reset(
        self,
        x0: float | None = None,
        y0: float | None = None,
        yaw0: float | None = None,
        v0: float | None = None,
        parameters: Mapping[str, float] | None = None,
        vehicle: str | Path | VehicleSet | None = None,
    ) -> PlantOutputs:
        """fmi2Reset and a new initialization on the same instance. Arguments left None keep
        their previous values; `parameters` replaces the previous overrides."""
        self._messages.clear()
        self._check(self._fmu.fmi2Reset(self._c), "fmi2Reset")
        if vehicle is not None:
            self._vehicle_set = self._load(vehicle)
        self._start(parameters, dict(x0=x0, y0=y0, yaw0=yaw0, v0=v0))
        return self._outputs

    def get_state(self) -> PlantState:
        """Snapshot of the complete FMU state (serialized)."""
        state = fmi2FMUstate()
        self._check(self._fmu.fmi2GetFMUstate(self._c, ctypes.byref(state)), "fmi2GetFMUstate")
        try:
            size = ctypes.c_size_t()
            self._check(
                self._fmu.fmi2SerializedFMUstateSize(self._c, state, ctypes.byref(size)),
                "fmi2SerializedFMUstateSize",
            )
            buf = ctypes.create_string_buffer(size.value)
            self._check(
                self._fmu.fmi2SerializeFMUstate(self._c, state, buf, size), "fmi2SerializeFMUstate"
            )
        finally:
            self._fmu.fmi2FreeFMUstate(self._c, ctypes.byref(state))
        return PlantState(data=buf.raw, time=self._time, outputs=self._outputs)

    def set_state(self, state: PlantState) -> None:
        """Restores a snapshot taken from this or another instance of the same FMU build."""
        buf = ctypes.create_string_buffer(state.data, len(state.data))
        self._check(
            self._fmu.fmi2DeSerializeFMUstate(
                self._c, buf, len(state.data), ctypes.byref(self._state_buffer)
            ),
            "fmi2DeSerializeFMUstate",
        )
        self._check(self._fmu.fmi2SetFMUstate(self._c, self._state_buffer), "fmi2SetFMUstate")
        self._time = state.time
        self._outputs = state.outputs

    def close(self) -> None:
        """Frees the instance (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._state_buffer:
            self._fmu.fmi2FreeFMUstate(self._c, ctypes.byref(self._state_buffer))
        self._fmu.freeInstance()

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
