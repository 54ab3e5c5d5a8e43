"""FMI 2.0 rules through raw ctypes: every function in every state, instantiation arguments,
communication points, platform strings and the logger's componentEnvironment."""

from __future__ import annotations

import ctypes
import math
from ctypes import byref, c_char_p, c_double, c_int, c_size_t, c_void_p

import pytest
from fmi2_ctypes import (
    CO_SIMULATION,
    DISCARD,
    DO_STEP_STATUS,
    ERROR,
    LAST_SUCCESSFUL_TIME,
    LEGAL,
    MODEL_EXCHANGE,
    OK,
    PENDING_STATUS,
    STATES,
    TERMINATED_KIND,
    Fmi2,
    binary_path,
    doubles,
    read_variables,
    uints,
)

from models.fmu_build import ensure_build

X_VR = 100  # output x
STEP = 0.01
# Status kinds the FMU does not provide: fmi2Discard is the standard's answer for them.
LEGAL_ANSWER = {"fmi2GetIntegerStatus": DISCARD, "fmi2GetStringStatus": DISCARD}
# The state after a legal call, where the call changes it.
TRANSITION = {
    "fmi2EnterInitializationMode": "initializationMode",
    "fmi2ExitInitializationMode": "stepComplete",
    "fmi2Terminate": "terminated",
    "fmi2Reset": "instantiated",
}


@pytest.fixture(scope="module")
def fmu(fmu_path):
    unzipped = ensure_build().unzipped
    guid, variables = read_variables(unzipped)
    return Fmi2(binary_path(unzipped), guid), variables


def _snapshot(fmi: Fmi2, c: int) -> c_void_p:
    snap = c_void_p()
    assert fmi.fmi2GetFMUstate(c, byref(snap)) == OK
    return snap


def _serialized(fmi: Fmi2, c: int) -> ctypes.Array:
    snap = _snapshot(fmi, c)
    size = c_size_t()
    assert fmi.fmi2SerializedFMUstateSize(c, snap, byref(size)) == OK
    buf = ctypes.create_string_buffer(size.value)
    assert fmi.fmi2SerializeFMUstate(c, snap, buf, size.value) == OK
    assert fmi.fmi2FreeFMUstate(c, byref(snap)) == OK
    return buf


def _call(fmi: Fmi2, c: int, fn: str, t: float):
    """One well-formed call of `fn`: (status, the value it returned or None).

    Snapshots and serialized bytes it needs are made first by calls legal in every state; a
    snapshot it returns (a c_void_p) is the caller's to free.
    """
    f = getattr(fmi, fn)
    out = c_double()
    status_out = c_int(-1)
    if fn == "fmi2SetDebugLogging":
        return f(c, 1, 1, (c_char_p * 1)(b"logAll")), None
    if fn == "fmi2SetupExperiment":
        return f(c, 0, 0.0, 0.0, 0, 0.0), None
    if fn in ("fmi2GetReal", "fmi2SetReal"):
        value = doubles([0.1])
        vr = X_VR if fn == "fmi2GetReal" else 1  # an output to read, an input to write
        return f(c, uints([vr]), 1, value), value[0]
    if fn.startswith(("fmi2Get", "fmi2Set")) and fn[7:] in ("Integer", "Boolean", "String"):
        return f(c, None, 0, None), None  # the FMU has only Real variables
    if fn == "fmi2GetFMUstate":
        snap = c_void_p()
        status = f(c, byref(snap))
        return status, snap
    if fn == "fmi2SetFMUstate":
        snap = _snapshot(fmi, c)
        return f(c, snap), snap
    if fn == "fmi2FreeFMUstate":
        snap = _snapshot(fmi, c)
        return f(c, byref(snap)), snap
    if fn == "fmi2SerializedFMUstateSize":
        snap, size = _snapshot(fmi, c), c_size_t()
        return f(c, snap, byref(size)), snap
    if fn == "fmi2SerializeFMUstate":
        snap, size = _snapshot(fmi, c), c_size_t()
        assert fmi.fmi2SerializedFMUstateSize(c, snap, byref(size)) == OK
        return f(c, snap, ctypes.create_string_buffer(size.value), size.value), snap
    if fn == "fmi2DeSerializeFMUstate":
        buf, snap = _serialized(fmi, c), c_void_p()
        return f(c, buf, len(buf), byref(snap)), snap
    if fn == "fmi2GetDirectionalDerivative":
        dv = doubles([1.0])
        return f(c, uints([X_VR]), 1, uints([1]), 1, dv, doubles([0.0])), None
    if fn in ("fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives"):
        return f(c, None, 0, None, None), None
    if fn == "fmi2DoStep":
        return f(c, t, STEP, 1), None
    if fn == "fmi2GetStatus":
        return f(c, DO_STEP_STATUS, byref(status_out)), status_out.value
    if fn == "fmi2GetRealStatus":
        return f(c, LAST_SUCCESSFUL_TIME, byref(out)), out.value
    if fn == "fmi2GetBooleanStatus":
        return f(c, TERMINATED_KIND, byref(status_out)), status_out.value
    if fn == "fmi2GetIntegerStatus":
        return f(c, DO_STEP_STATUS, byref(status_out)), None
    if fn == "fmi2GetStringStatus":
        return f(c, PENDING_STATUS, byref(c_char_p())), None  # the only kind with a string
    return f(c), None  # EnterInitializationMode, ExitInitializationMode, Terminate, Reset, Cancel


# Non-mutating probes whose legality differs from state to state: which of them answer OK
# names the state (derived from the state table, not from the FMU).
PROBES = ("fmi2GetReal", "fmi2SetInteger", "fmi2GetStatus", "fmi2GetRealOutputDerivatives")


def _probe(fmi: Fmi2, c: int) -> str:
    seen = tuple(_call(fmi, c, p, 0.0)[0] == OK for p in PROBES)
    named = [s for s in STATES if tuple(s in LEGAL[p] for p in PROBES) == seen]
    assert len(named) == 1, f"probe answers {seen} match no single state"
    return named[0]


def test_probes_tell_every_state_apart():
    signatures = {tuple(s in LEGAL[p] for p in PROBES) for s in STATES}
    assert len(signatures) == len(STATES)


def _fresh(fmi: Fmi2, variables, state: str) -> tuple[int, float]:
    c = fmi.instantiate(b"matrix", env=0x5EED)
    fmi.drive(c, state, variables)
    t = {"stepComplete": STEP, "terminated": STEP}.get(state, 0.0)
    return c, t


@pytest.mark.req("FMU-015")
@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("fn", sorted(LEGAL))
def test_function_in_state(fmu, fn, state):
    fmi, variables = fmu
    c, t = _fresh(fmi, variables, state)
    assert _probe(fmi, c) == state
    start = len(fmi.log)
    status, value = _call(fmi, c, fn, t)
    new = fmi.log[start:]
    if state in LEGAL[fn]:
        assert status == LEGAL_ANSWER.get(fn, OK), f"{fn} in {state}: {status} {new}"
        assert not [m for m in new if m[2] == ERROR]
        expected = TRANSITION.get(fn, state)
        if fn == "fmi2GetRealStatus":
            assert value == t
        if fn == "fmi2GetStatus":
            assert value == OK
        if fn == "fmi2GetBooleanStatus":
            assert value == 0  # the slave does not ask to terminate
        if fn == "fmi2GetReal":
            assert math.isfinite(value) == (state != "error")
    else:
        assert status == ERROR, f"{fn} in {state} is illegal but answered {status}"
        mine = [m for m in new if m[2] == ERROR and fn in m[4]]
        assert mine, f"{fn} in {state}: no logged message naming the function: {new}"
        assert all(m[0] == 0x5EED and m[1] == "matrix" for m in mine)
        expected = state
    if isinstance(value, c_void_p) and value.value:
        assert fmi.fmi2FreeFMUstate(c, byref(value)) == OK
        assert value.value is None
    assert _probe(fmi, c) == expected  # still answers, in the state the table says
    fmi.fmi2FreeInstance(c)


@pytest.mark.req("FMU-015")
@pytest.mark.parametrize("state", STATES)
def test_free_instance_in_every_state_and_the_library_lives_on(fmu, state):
    fmi, variables = fmu
    c, _ = _fresh(fmi, variables, state)
    fmi.fmi2FreeInstance(c)
    fmi.fmi2FreeInstance(None)
    other, t = _fresh(fmi, variables, "stepComplete")
    assert fmi.fmi2DoStep(other, t, STEP, 1) == OK
    fmi.fmi2FreeInstance(other)


@pytest.mark.req("FMU-015")
def test_derivative_and_status_details(fmu):
    fmi, variables = fmu
    c, t = _fresh(fmi, variables, "stepComplete")
    one = uints([1])
    order = (c_int * 1)(1)
    start = len(fmi.log)
    # canInterpolateInputs and maxOutputDerivativeOrder are false/0: any nvr > 0 is an error.
    assert fmi.fmi2SetRealInputDerivatives(c, one, 1, order, doubles([1.0])) == ERROR
    assert fmi.fmi2GetRealOutputDerivatives(c, uints([X_VR]), 1, order, doubles([0.0])) == ERROR
    assert sum(m[2] == ERROR for m in fmi.log[start:]) == 2
    out, flag = c_double(), c_int(-1)
    for kind in (DO_STEP_STATUS, TERMINATED_KIND):
        assert fmi.fmi2GetRealStatus(c, kind, byref(out)) == DISCARD
    assert fmi.fmi2GetStatus(c, LAST_SUCCESSFUL_TIME, byref(flag)) == DISCARD
    assert fmi.fmi2GetBooleanStatus(c, DO_STEP_STATUS, byref(flag)) == DISCARD
    for fn in ("fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetBooleanStatus"):
        assert getattr(fmi, fn)(c, DO_STEP_STATUS, None) == ERROR  # NULL value
    assert fmi.fmi2DoStep(c, t, STEP, 1) == OK
    assert fmi.fmi2GetRealStatus(c, LAST_SUCCESSFUL_TIME, byref(out)) == OK
    assert out.value == t + STEP
    fmi.fmi2FreeInstance(c)


# ---- FMU-016: instantiation arguments ----


def _instantiate(fmi: Fmi2, name=b"arg", kind=CO_SIMULATION, guid=None, **callbacks):
    """fmi2Instantiate with one argument changed (NULL fmuResourceLocation throughout)."""
    cb = byref(fmi.callbacks(env=0xA11, **callbacks))
    return fmi.fmi2Instantiate(name, kind, fmi.guid if guid is None else guid, None, cb, 0, 0)


@pytest.mark.req("FMU-016")
@pytest.mark.parametrize(
    "case, kwargs, words",
    [
        ("wrong GUID", {"guid": b"{00000000-0000-0000-0000-000000000000}"}, "GUID"),
        ("NULL GUID", {"guid": ctypes.c_char_p()}, "GUID"),
        ("NULL name", {"name": None}, "instanceName"),
        ("empty name", {"name": b""}, "instanceName"),
        ("Model Exchange", {"kind": MODEL_EXCHANGE}, "Co-Simulation"),
        ("unknown type", {"kind": 7}, "Co-Simulation"),
        ("NULL memory", {"memory": False}, "allocateMemory"),
    ],
)
def test_bad_instantiate_arguments_give_null_and_a_message(fmu, case, kwargs, words):
    fmi, _ = fmu
    start = len(fmi.log)
    assert not _instantiate(fmi, **kwargs), case
    new = fmi.log[start:]
    assert len(new) == 1 and new[0][2] == ERROR
    assert new[0][0] == 0xA11 and "fmi2Instantiate" in new[0][4] and words in new[0][4]


@pytest.mark.req("FMU-016")
def test_null_callbacks_and_null_allocators_without_a_logger_give_null(fmu):
    fmi, _ = fmu
    start = len(fmi.log)
    assert not fmi.fmi2Instantiate(b"x", CO_SIMULATION, fmi.guid, None, None, 0, 0)
    assert not _instantiate(fmi, logger=False, memory=False)
    assert fmi.log[start:] == []  # nobody to tell, and no crash


@pytest.mark.req("FMU-016")
def test_null_resource_location_gives_a_working_instance(fmu):
    fmi, variables = fmu
    c = _instantiate(fmi)  # fmuResourceLocation NULL
    assert c
    fmi.drive(c, "stepComplete", variables)
    assert fmi.fmi2DoStep(c, STEP, STEP, 1) == OK
    assert fmi.get_real(c, X_VR)[0] == OK
    fmi.fmi2FreeInstance(c)


# ---- FMU-017: communication points ----


def _last_time(fmi: Fmi2, c: int) -> float:
    out = c_double()
    assert fmi.fmi2GetRealStatus(c, LAST_SUCCESSFUL_TIME, byref(out)) == OK
    return out.value


def _refused(fmi: Fmi2, c: int, t: float, h: float, words: str) -> None:
    before = _last_time(fmi, c)
    start = len(fmi.log)
    assert fmi.fmi2DoStep(c, t, h, 1) == ERROR, (t, h)
    assert any("fmi2DoStep" in m[4] and words in m[4] for m in fmi.log[start:])
    assert _last_time(fmi, c) == before  # nothing advanced


def _initialized(fmu, stop: float | None = None, start_time: float = 0.0, **params) -> int:
    fmi, variables = fmu
    c = fmi.instantiate(b"points")
    if params:
        assert fmi.set_reals(c, variables, params) == OK
    defined = stop is not None
    assert fmi.fmi2SetupExperiment(c, 0, 0.0, start_time, int(defined), stop or 0.0) == OK
    assert fmi.fmi2EnterInitializationMode(c) == OK
    assert fmi.fmi2ExitInitializationMode(c) == OK
    return c


@pytest.mark.req("FMU-017")
def test_first_step_starts_at_the_start_time_and_later_ones_at_the_last_point(fmu):
    fmi, _ = fmu
    c = _initialized(fmu, start_time=2.5)
    _refused(fmi, c, 0.0, 0.1, "currentCommunicationPoint")
    assert fmi.fmi2DoStep(c, 2.5, 0.1, 1) == OK
    assert _last_time(fmi, c) == 2.5 + 0.1
    _refused(fmi, c, 2.5, 0.1, "currentCommunicationPoint")  # the old point again
    _refused(fmi, c, 2.7, 0.1, "currentCommunicationPoint")  # a point not yet reached
    _refused(fmi, c, math.nan, 0.1, "currentCommunicationPoint")
    assert fmi.fmi2DoStep(c, 2.6, 0.1, 1) == OK
    fmi.fmi2FreeInstance(c)


@pytest.mark.req("FMU-017")
def test_a_step_past_the_stop_time_is_an_error(fmu):
    fmi, _ = fmu
    c = _initialized(fmu, stop=1.0)
    _refused(fmi, c, 0.0, 1.5, "stop time")
    for k in range(4):
        assert fmi.fmi2DoStep(c, 0.25 * k, 0.25, 1) == OK
    _refused(fmi, c, 1.0, 0.01, "stop time")
    assert fmi.get_real(c, X_VR)[0] == OK
    assert fmi.fmi2Terminate(c) == OK
    fmi.fmi2FreeInstance(c)
    free = _initialized(fmu)  # the same steps without a stop time pass
    assert fmi.fmi2DoStep(free, 0.0, 1.5, 1) == OK
    fmi.fmi2FreeInstance(free)


def _discarded(fmi: Fmi2, c: int, h: float) -> None:
    """fmi2Discard (FMI 2.0 sec. 4.2.3: the master may retry with a smaller step), logged in
    logStatusDiscard, and nothing computed: the last successful time stays where it was."""
    before = _last_time(fmi, c)
    start = len(fmi.log)
    assert fmi.fmi2DoStep(c, before, h, 1) == DISCARD, h
    assert [m[3] for m in fmi.log[start:] if "internal steps" in m[4]] == ["logStatusDiscard"]
    assert _last_time(fmi, c) == before


@pytest.mark.req("FMU-017")
def test_a_step_of_more_than_a_million_internal_steps_is_discarded(fmu):
    fmi, _ = fmu
    c = _initialized(fmu)
    assert fmi.fmi2SetDebugLogging(c, 1, 0, None) == OK
    for h in (1000.5, 1e300):
        _discarded(fmi, c, h)
    for h in (0.0, -0.01, math.nan, math.inf):
        _refused(fmi, c, 0.0, h, "communicationStepSize")
    # The importer retries the same interval in shorter steps on the same instance.
    assert fmi.fmi2DoStep(c, 0.0, 500.0, 1) == OK
    assert fmi.fmi2DoStep(c, 500.0, 500.5, 1) == OK
    assert _last_time(fmi, c) == 1000.5
    fmi.fmi2FreeInstance(c)
    fine = _initialized(fmu, internal_step=1e-4)  # the limit follows the internal step
    assert fmi.fmi2SetDebugLogging(fine, 1, 0, None) == OK
    _discarded(fmi, fine, 100.5)
    assert fmi.fmi2DoStep(fine, 0.0, STEP, 1) == OK
    fmi.fmi2FreeInstance(fine)


# ---- FMU-018: platform, version, logger ----


@pytest.mark.req("FMU-018")
def test_types_platform_and_version(fmu):
    fmi, _ = fmu
    assert fmi.fmi2GetTypesPlatform() == b"default"
    assert fmi.fmi2GetVersion() == b"2.0"


@pytest.mark.req("FMU-018")
def test_logger_receives_component_environment_and_instance_name(fmu):
    fmi, variables = fmu
    a = fmi.instantiate(b"plant-A", env=0x1234)
    b = fmi.instantiate(b"plant-B", env=0xBEEF0)
    start = len(fmi.log)
    assert fmi.fmi2DoStep(a, 0.0, STEP, 1) == ERROR
    assert fmi.fmi2Terminate(b) == ERROR
    assert [(m[0], m[1]) for m in fmi.log[start:]] == [(0x1234, "plant-A"), (0xBEEF0, "plant-B")]
    # Non-error categories too, once logging is on.
    assert fmi.fmi2SetDebugLogging(b, 1, 1, (c_char_p * 1)(b"logEvents")) == OK
    start = len(fmi.log)
    fmi.drive(b, "stepComplete", variables)
    events = [m for m in fmi.log[start:] if m[3] == "logEvents"]
    assert events and all(m[:3] == (0xBEEF0, "plant-B", OK) for m in events)
    fmi.fmi2FreeInstance(a)
    fmi.fmi2FreeInstance(b)
