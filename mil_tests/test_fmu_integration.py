"""Our FMU as an integrator meets it outside Python (issue 17, part A): a binary rebuilt from
sources/ loads in a host that does not link libm; the sources compile against FMI 2.0.0-style
headers (const callback fields), C99 and C11, pedantic; every declared range is accepted alone;
unstable body modes are refused; metadata, log categories and ABS in reverse."""

from __future__ import annotations

import ctypes
import datetime
import math
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmi2_ctypes import ERROR, OK, WARNING, Fmi2, binary_path, doubles, read_variables, uints
from fmpy import read_model_description, simulate_fmu
from fmpy.model_description import read_build_description

from models.fmu_build import ensure_build, fmi_headers_dir
from models.plant import Plant, PlantInputs

LOADER_C = r"""
/* A host that links neither libm nor the FMU: dlopen(), fmi2Instantiate, 10 x fmi2DoStep. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    printf("log %s %d %s: %s\n", name, (int)status, category, message);
}

#define RESOLVE(T, name) T name = (T)dlsym(lib, #name); if (!name) { puts("no " #name); return 3; }

int main(int argc, char **argv) {
    if (argc != 3) { return 4; }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) { printf("dlopen failed: %s\n", dlerror()); return 2; }
    RESOLVE(fmi2InstantiateTYPE *, fmi2Instantiate)
    RESOLVE(fmi2SetupExperimentTYPE *, fmi2SetupExperiment)
    RESOLVE(fmi2EnterInitializationModeTYPE *, fmi2EnterInitializationMode)
    RESOLVE(fmi2ExitInitializationModeTYPE *, fmi2ExitInitializationMode)
    RESOLVE(fmi2DoStepTYPE *, fmi2DoStep)
    RESOLVE(fmi2GetRealTYPE *, fmi2GetReal)
    RESOLVE(fmi2FreeInstanceTYPE *, fmi2FreeInstance)
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], NULL, &cb, 0, 0);
    if (c == NULL) { puts("instantiate failed"); return 5; }
    if (fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) {
        return 6;
    }
    for (int k = 0; k < 10; ++k) {
        if (fmi2DoStep(c, 0.01 * k, 0.01, fmi2True) != fmi2OK) { return 7; }
    }
    const fmi2ValueReference x = 100;
    double value = 0.0;
    fmi2GetReal(c, &x, 1, &value);
    printf("x %.17g\n", value);
    fmi2FreeInstance(c);
    return 0;
}
"""
# The workaround the README gives for fmpy's generic build, which links no library.
LDFLAGS_WORKAROUND = "-Wl,--no-as-needed -lm"
STRICT = ("-Wall", "-Wextra", "-Werror", "-pedantic")


def _gcc() -> str:
    gcc = shutil.which("gcc") or shutil.which("cc")
    assert gcc is not None, "no C compiler (gcc or cc) on PATH"
    return gcc


@pytest.fixture(scope="module")
def build():
    return ensure_build()


@pytest.fixture(scope="module")
def loader(tmp_path_factory) -> Path:
    """The C host, built without libm (checked: no libm among its needed libraries)."""
    folder = tmp_path_factory.mktemp("loader")
    (folder / "loader.c").write_text(LOADER_C)
    exe = folder / "loader"
    subprocess.run(
        [_gcc(), "-std=c11", "-Wl,--as-needed", "-I", str(fmi_headers_dir()), "-o", str(exe)]
        + [str(folder / "loader.c"), "-ldl"],
        check=True,
        capture_output=True,
    )
    needed = subprocess.run(["readelf", "-d", str(exe)], capture_output=True, text=True).stdout
    assert "libm.so" not in needed
    return exe


def _load(loader: Path, so: Path, guid: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(loader), str(so), guid], capture_output=True, text=True, timeout=60, check=False
    )


def _loads(loader: Path, so: Path, guid: str) -> float:
    done = _load(loader, so, guid)
    assert done.returncode == 0, f"{so}: {done.stdout} {done.stderr}"
    return float(done.stdout.split()[-1])


def _fmpy_compile(fmu: Path, tmp: Path, ldflags: str | None) -> Path:
    """`fmpy compile` of a copy of the FMU (with LDFLAGS when given); the rebuilt binary."""
    copy = tmp / f"rebuilt-{'plain' if ldflags is None else 'lm'}.fmu"
    shutil.copy(fmu, copy)
    env = {k: v for k, v in os.environ.items() if k != "LDFLAGS"}
    if ldflags is not None:
        env["LDFLAGS"] = ldflags
    subprocess.run(
        [sys.executable, "-m", "fmpy.cli", "compile", str(copy)],
        check=True,
        capture_output=True,
        cwd=tmp,
        env=env,
    )
    out = tmp / copy.stem
    with zipfile.ZipFile(copy) as archive:
        archive.extract("binaries/linux64/VehiclePlant.so", out)
    return out / "binaries/linux64/VehiclePlant.so"


# ---- FMX-001: libm ----


@pytest.mark.req("FMX-001")
def test_sources_declare_the_math_library(build):
    configs = read_build_description(str(build.fmu), validate=True)  # against the FMI 3 schema
    assert [c.modelIdentifier for c in configs] == ["VehiclePlant"]
    with zipfile.ZipFile(build.fmu) as archive:
        root = ET.fromstring(archive.read("sources/buildDescription.xml"))
        names = archive.namelist()
    libraries = root.findall("BuildConfiguration/Library")
    assert [(lib.get("name"), lib.get("external")) for lib in libraries] == [("m", "true")]
    assert "sources/CMakeLists.txt" in names


@pytest.mark.req("FMX-001")
def test_binaries_load_in_a_host_without_libm(build, loader, tmp_path):
    guid = read_model_description(str(build.fmu)).guid
    shipped = _loads(loader, binary_path(build.unzipped), guid)
    assert shipped > 0.1  # 0.1 s from v0 = 20 m/s

    # The standalone recipe in sources/, as an integrator runs it.
    sources = tmp_path / "sources"
    shutil.copytree(build.unzipped / "sources", sources)
    cmake = ["cmake", "-S", str(sources), "-B", str(tmp_path / "b")]
    subprocess.run(
        [*cmake, f"-DFMI_HEADERS_DIR={fmi_headers_dir()}"], check=True, capture_output=True
    )
    subprocess.run(["cmake", "--build", str(tmp_path / "b")], check=True, capture_output=True)
    assert _loads(loader, tmp_path / "b" / "VehiclePlant.so", guid) == shipped

    # fmpy's generic build links no library: the host misses libm, as the README says ...
    plain = _load(loader, _fmpy_compile(build.fmu, tmp_path, None), guid)
    assert plain.returncode == 2 and "undefined symbol" in plain.stdout, plain.stdout
    # ... and the README's one-line workaround fixes it.
    assert _loads(loader, _fmpy_compile(build.fmu, tmp_path, LDFLAGS_WORKAROUND), guid) == shipped


@pytest.mark.req("FMX-001")
def test_readme_gives_the_workaround():
    readme = (Path(__file__).resolve().parent.parent / "fmu_src" / "README.md").read_text()
    assert f'LDFLAGS="{LDFLAGS_WORKAROUND}" fmpy compile' in readme


# ---- FMX-002: FMI 2.0.0 headers, C99 and C11 ----


def _fmi200_headers(folder: Path) -> Path:
    """fmpy's FMI 2.0 headers with the fmi2CallbackFunctions fields const, as in FMI 2.0.0."""
    folder.mkdir()
    src = fmi_headers_dir()
    for name in ("fmi2Functions.h", "fmi2TypesPlatform.h"):
        shutil.copy(src / name, folder / name)
    text = (src / "fmi2FunctionTypes.h").read_text()
    head, rest = text.split("typedef struct {", 1)
    body, tail = rest.split("} fmi2CallbackFunctions;", 1)
    fields = [line for line in body.splitlines() if line.strip()]
    assert len(fields) == 5
    body = "\n".join("   const " + line.strip() for line in fields) + "\n"
    (folder / "fmi2FunctionTypes.h").write_text(
        f"{head}typedef struct {{\n{body}}} fmi2CallbackFunctions;{tail}"
    )
    return folder


def _compile(sources: list[Path], include: list[Path], std: str, tmp: Path) -> str:
    errors = []
    for src in sources:
        args = [_gcc(), f"-std={std}", *STRICT, "-c", str(src), "-o", str(tmp / "x.o")]
        done = subprocess.run(
            args + [f"-I{d}" for d in include], capture_output=True, text=True, check=False
        )
        if done.returncode != 0:
            errors.append(f"{src.name} ({std}): {done.stderr}")
    return "\n".join(errors)


@pytest.mark.req("FMX-002")
def test_sources_compile_against_fmi_2_0_0_headers_c99_and_c11(build, tmp_path):
    headers = _fmi200_headers(tmp_path / "fmi200")
    probe = tmp_path / "probe.c"  # the test header really has const fields
    probe.write_text(
        '#include "fmi2Functions.h"\n'
        "void f(fmi2CallbackFunctions *a, const fmi2CallbackFunctions *b);\n"
        "void f(fmi2CallbackFunctions *a, const fmi2CallbackFunctions *b) { *a = *b; }\n"
    )
    assert "read-only" in _compile([probe], [headers], "c11", tmp_path)
    sources2 = sorted((build.unzipped / "sources").glob("*.c"))
    sources3 = sorted((build.unzipped3 / "sources").glob("*.c"))
    assert {p.name for p in sources2} >= {"fmi2_wrapper.c", "vm_model.c", "vm_variables.c"}
    assert "fmi3_wrapper.c" in {p.name for p in sources3}
    for std in ("c99", "c11"):
        assert _compile(sources2, [build.unzipped / "sources", headers], std, tmp_path) == ""
        fmi3 = [build.unzipped3 / "sources", fmi_headers_dir()]
        assert _compile(sources3, fmi3, std, tmp_path) == ""


# ---- FMX-003 and FMX-004: ranges and body modes ----


@pytest.fixture(scope="module")
def fmu(build):
    guid, variables = read_variables(build.unzipped)
    return Fmi2(binary_path(build.unzipped), guid), variables


def _init(fmi: Fmi2, c: int, reals: dict[str, float], variables, flags=None) -> int:
    if reals and fmi.set_reals(c, variables, reals) != OK:
        return ERROR
    for name, on in (flags or {}).items():
        assert fmi.fmi2SetBoolean(c, uints([variables[name].vr]), 1, (ctypes.c_int * 1)(on)) == OK
    assert fmi.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert fmi.fmi2EnterInitializationMode(c) == OK
    return fmi.fmi2ExitInitializationMode(c)


def _steer_and_brake(fmi: Fmi2, c: int, variables, seconds: float = 2.0) -> np.ndarray:
    """Outputs after each 10 ms step: steering-wheel 2 rad from 0.1 s, brake 8 m/s^2 from 0.3 s."""
    steer, brake = variables["steering_wheel_angle_cmd"].vr, variables["brake_decel_demand"].vr
    outputs = [v.vr for v in variables.values() if v.causality == "output"]
    out = doubles([0.0] * len(outputs))
    rows = []
    for k in range(round(seconds / 0.01)):
        t = 0.01 * k
        values = doubles([2.0 if t >= 0.1 else 0.0, 8.0 if t >= 0.3 else 0.0])
        assert fmi.fmi2SetReal(c, uints([steer, brake]), 2, values) == OK
        assert fmi.fmi2DoStep(c, t, 0.01, 1) == OK, (t, fmi.log[-1:])
        assert fmi.fmi2GetReal(c, uints(outputs), len(outputs), out) == OK
        rows.append(out[: len(outputs)])
    return np.array(rows)


@pytest.mark.req("FMX-003")
def test_every_parameter_alone_at_its_declared_bounds_initializes_and_stays_finite(fmu):
    fmi, variables = fmu
    params = [v for v in variables.values() if v.causality == "parameter"]
    assert len(params) == 71
    runs = 0
    for v in params:
        for bound in (0.0, 1.0) if v.type == "Boolean" else (v.min, v.max):
            c = fmi.instantiate(b"sweep")
            try:
                if v.type == "Boolean":
                    status = _init(fmi, c, {}, variables, {v.name: int(bound)})
                else:
                    status = _init(fmi, c, {v.name: bound}, variables)
                assert status == OK, (v.name, bound, fmi.log[-1:])
                rows = _steer_and_brake(fmi, c, variables)
                assert np.isfinite(rows).all(), (v.name, bound)
                runs += 1
            finally:
                fmi.fmi2FreeInstance(c)
    assert runs == 142


@pytest.mark.req("FMX-003")
def test_values_just_outside_the_declared_range_are_refused_with_the_range(fmu):
    fmi, variables = fmu
    c = fmi.instantiate(b"outside")
    try:
        for v in variables.values():
            if v.causality == "output" or v.type == "Boolean":
                continue
            for bad in (math.nextafter(v.min, -math.inf), math.nextafter(v.max, math.inf)):
                start = len(fmi.log)
                assert fmi.set_reals(c, variables, {v.name: bad}) == ERROR, v.name
                text = fmi.log[start][4]
                assert v.name in text and f"[{v.min:g}, {v.max:g}]" in text, text
    finally:
        fmi.fmi2FreeInstance(c)


def _start(variables, name: str) -> float:
    return variables[name].start


@pytest.mark.req("FMX-004")
def test_roll_and_pitch_inertias_too_small_for_the_step_are_refused_naming_them(fmu):
    """Semi-implicit Euler with explicit damping on m x'' = -k x - c x' is stable for h w < 2
    and h c / m < 2; the FMU keeps a factor 4 (0.5), as for its wheel-hop mode. The roll and
    pitch stiffness and damping here: corner springs and dampers at half the track (roll) or
    at the axle distance (pitch), anti-roll bars added to the roll stiffness."""
    fmi, variables = fmu
    s = {n: _start(variables, n) for n in variables if variables[n].causality == "parameter"}
    h = s["internal_step"]
    dampers = {"damper_front": 15000.0, "damper_rear": 15000.0}  # damping-limited roll
    tf, tr = s["track_front"], s["track_rear"]
    c_roll = 0.5 * (dampers["damper_front"] * tf**2 + dampers["damper_rear"] * tr**2)
    k_roll = (
        0.5 * (s["spring_front"] * tf**2 + s["spring_rear"] * tr**2)
        + s["arb_front"]
        + s["arb_rear"]
    )
    ixx_limit = max(4.0 * h * h * k_roll, 2.0 * h * c_roll)
    springs = {"spring_front": 5.0e6}  # stiffness-limited pitch
    lf, lr = s["lf"], s["lr"]
    k_pitch = 2.0 * (springs["spring_front"] * lf**2 + s["spring_rear"] * lr**2)
    c_pitch = 2.0 * (s["damper_front"] * lf**2 + s["damper_rear"] * lr**2)
    iyy_limit = max(4.0 * h * h * k_pitch, 2.0 * h * c_pitch)
    assert ixx_limit == pytest.approx(74.9, rel=1e-3) and iyy_limit == pytest.approx(63.1, rel=1e-3)
    for name, limit, extra, mode in (
        ("ixx", ixx_limit, dampers, "roll mode"),
        ("iyy", iyy_limit, springs, "pitch mode"),
    ):
        for value, want in ((0.99 * limit, ERROR), (1.01 * limit, OK)):
            c = fmi.instantiate(b"modes")
            try:
                start = len(fmi.log)
                assert _init(fmi, c, {**extra, name: value}, variables) == want, (name, value)
                if want == ERROR:
                    text = fmi.log[start][4]
                    assert f"{name} = {value:g}" in text and mode in text, text
                else:
                    assert np.isfinite(_steer_and_brake(fmi, c, variables)).all()
            finally:
                fmi.fmi2FreeInstance(c)


# ---- FMX-005: metadata ----


def _description(fmu_file: Path) -> ET.Element:
    with zipfile.ZipFile(fmu_file) as archive:
        return ET.fromstring(archive.read("modelDescription.xml"))


@pytest.mark.req("FMX-005")
@pytest.mark.parametrize("fmi", [2, 3])
def test_model_description_metadata(build, fmi):
    root = _description(build.fmu_of(fmi))
    assert root.get("version") and root.get("author")
    when = datetime.datetime.fromisoformat(root.get("generationDateAndTime").replace("Z", "+00:00"))
    assert when.tzinfo is not None and when.year >= 2024
    tool = root.get("generationTool")
    assert tool and "/" not in tool and not tool.endswith(".py")
    units = {u.get("name"): u for u in root.iter("Unit")}
    factors = {
        (name, d.get("name")): float(d.get("factor"))
        for name, u in units.items()
        for d in u
        if d.tag == "DisplayUnit"
    }
    assert factors[("rad", "deg")] == pytest.approx(180.0 / math.pi, rel=1e-15)
    assert factors[("m/s", "km/h")] == pytest.approx(3.6, rel=1e-15)
    md = read_model_description(str(build.fmu_of(fmi)))
    for v in md.modelVariables:
        if v.unit == "rad":
            assert v.displayUnit == "deg", v.name
        if v.unit == "m/s":
            assert v.displayUnit == "km/h", v.name
    flag = next(v for v in md.modelVariables if v.name == "abs_enabled")
    assert flag.type == "Boolean" and flag.start in ("true", True)


@pytest.mark.req("FMX-005")
def test_the_default_experiment_moves(build):
    result = simulate_fmu(str(build.fmu))  # start values and default experiment only
    assert result["time"][-1] == pytest.approx(10.0)
    assert result["x"][-1] > 100.0 and result["vx"][-1] > 10.0  # coasting from 20 m/s


# ---- FMX-006: log categories ----


@pytest.mark.req("FMX-006")
def test_log_events_report_abs_activity_and_warnings_are_used(fmu):
    fmi, variables = fmu
    c = fmi.instantiate(b"events", env=0x77)
    try:
        cats = (ctypes.c_char_p * 1)(b"logEvents")
        assert fmi.fmi2SetDebugLogging(c, 1, 1, cats) == OK
        mu = {f"mu_{w}": 0.3 for w in ("fl", "fr", "rl", "rr")}
        assert _init(fmi, c, {"v0": 25.0, **mu, "brake_decel_demand": 8.0}, variables) == OK
        start = len(fmi.log)
        for k in range(1000):  # to a stop: below abs_min_speed the pressure goes back to full
            assert fmi.fmi2DoStep(c, 0.01 * k, 0.01, 1) == OK
        events = [m for m in fmi.log[start:] if m[3] == "logEvents"]
        assert all(m[0] == 0x77 and m[2] == OK for m in events)
        released = [m[4] for m in events if "ABS releases brake pressure" in m[4]]
        assert {text.split()[-1] for text in released} == {"FL", "FR", "RL", "RR"}
        first = min(float(text.split()[2]) for text in released)
        assert first > 0.35  # not before the brake's dead time
        assert any("ABS back to full pressure" in m[4] for m in events)
    finally:
        fmi.fmi2FreeInstance(c)
    quiet = fmi.instantiate(b"quiet")  # logging off: the same run logs nothing
    try:
        start = len(fmi.log)
        assert _init(fmi, quiet, {"v0": 25.0, **mu, "brake_decel_demand": 8.0}, variables) == OK
        for k in range(300):
            assert fmi.fmi2DoStep(quiet, 0.01 * k, 0.01, 1) == OK
        assert fmi.log[start:] == []
    finally:
        fmi.fmi2FreeInstance(quiet)
    odd = fmi.instantiate(b"footprint")  # an inconsistent footprint: a warning, not a refusal
    try:
        assert fmi.fmi2SetDebugLogging(odd, 1, 1, (ctypes.c_char_p * 1)(b"logStatusWarning")) == OK
        start = len(fmi.log)
        assert _init(fmi, odd, {"length": 5.5}, variables) == OK
        warnings = fmi.log[start:]
        assert [(m[2], m[3]) for m in warnings] == [(WARNING, "logStatusWarning")]
        assert "length = 5.5" in warnings[0][4]
    finally:
        fmi.fmi2FreeInstance(odd)


# ---- FMX-007: ABS in reverse ----


def _reverse_and_brake(fmu_path: Path, abs_on: bool) -> list:
    """Reverse to about 8 m/s on dry road, then brake 8 m/s^2 on mu 0.3 until nearly stopped."""
    plant = Plant(fmu_path, v0=0.0, parameters={"abs_enabled": 1.0 if abs_on else 0.0})
    try:
        rows = []
        while plant.outputs.vx > -8.0:
            plant.step(PlantInputs(drive_torque=-2500.0), 0.01)
            assert plant.time < 10.0
        for _ in range(600):
            out = plant.step(PlantInputs(brake_decel=8.0, mu=(0.3, 0.3, 0.3, 0.3)), 0.01)
            rows.append(out)
        return rows
    finally:
        plant.close()


def _locked_time(rows: list, wheel: int) -> float:
    """Seconds with the wheel standing still while the car slides faster than 2 m/s."""
    return 0.01 * sum(1 for r in rows if r.wheel_speed[wheel] == 0.0 and abs(r.vx) > 2.0)


@pytest.mark.req("FMX-007")
def test_abs_keeps_the_wheels_turning_when_the_car_moves_backwards(fmu_path):
    with_abs = _reverse_and_brake(fmu_path, abs_on=True)
    without = _reverse_and_brake(fmu_path, abs_on=False)
    braking = [r for r in with_abs if r.brake_decel_level > 7.9 and abs(r.vx) > 2.0]
    assert len(braking) > 50 and all(r.vx < 0.0 for r in braking)  # really backwards
    for wheel in range(4):
        assert _locked_time(with_abs, wheel) < 0.1, wheel
        # The braking slip (in the wheel's direction of travel) stays near the tire's peak.
        assert max(abs(r.slip_ratio[wheel]) for r in braking) < 0.5, wheel
    assert _locked_time(without, 0) > 0.5 and _locked_time(without, 1) > 0.5
