"""Startup work of issue 18: what the `mil` command and the controller import, and the scipy
calls that replaced python-control in the MPC giving python-control's numbers bit for bit."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("matplotlib", "asammdf", "dask", "control", "scipy", "fmpy", "pandas", "sympy")


def _modules_after(code: str) -> set[str]:
    """Top-level packages imported by `code` in a fresh interpreter (this checkout first)."""
    probe = code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))\n"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", probe], env=env, cwd=ROOT, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    return set(json.loads(out.stdout.splitlines()[-1]))


@pytest.mark.req("PRP-001")
@pytest.mark.parametrize("command", ["", "run", "campaign", "fmu", "identify", "scenario"])
def test_help_imports_no_heavy_library(command):
    argv = ["--help"] if not command else [command, "--help"]
    code = (
        "import contextlib, io\nimport mil.cli\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        f"    mil.cli.main({argv!r})"
    )
    loaded = {m.split(".")[0] for m in _modules_after(code)}
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


@pytest.mark.req("PRP-001")
def test_help_still_lists_every_command():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-m", "mil.cli", "--help"], env=env, capture_output=True, text=True
    )
    assert out.returncode == 0
    listed = out.stdout.split("{", 1)[1].split("}", 1)[0].split(",")
    expected = "run scenarios reproduce whatif campaign fmu identify trace protocols bench scenario"
    assert sorted(listed) == sorted(expected.split())


@pytest.mark.req("PRP-002")
def test_controller_does_not_import_python_control_or_scipy_stats():
    loaded = _modules_after(
        "from controller.config import build_controller\n"
        "from mil.controller_files import load_profile\n"
        "build_controller(load_profile('paper'))"
    )
    assert "control" not in loaded
    assert not {
        m for m in loaded if m.startswith(("scipy.stats", "scipy.interpolate", "scipy.special"))
    }


@pytest.mark.req("PRP-002")
@pytest.mark.parametrize("speed", [2.0, 8.5, 25.0, 44.5])
def test_mpc_discretisation_and_lqr_equal_python_control_bit_for_bit(speed):
    control = pytest.importorskip("control")
    from controller.lateral_mpc import LateralMpcConfig, _state_weights, dlqr, error_dynamics, zoh
    from mil.controller_files import load_controller_vehicle

    cfg = LateralMpcConfig()
    model = error_dynamics(load_controller_vehicle(), speed)
    sys_d = control.c2d(control.ss(model.A, model.B, np.eye(5), np.zeros((5, 2))), cfg.model_dt)
    ad, bd = zoh(model, cfg.model_dt)
    assert ad.tobytes() == np.asarray(sys_d.A).tobytes()
    assert bd.tobytes() == np.asarray(sys_d.B).tobytes()
    q, r = _state_weights(cfg), np.array([[cfg.r_steer]])
    gain_ref, riccati_ref, _ = control.dlqr(ad, bd[:, :1], q, r)
    gain, riccati = dlqr(ad, bd[:, :1], q, r)
    assert gain.tobytes() == np.asarray(gain_ref).tobytes()
    assert riccati.tobytes() == np.asarray(riccati_ref).tobytes()


@pytest.mark.req("PRP-002")
@pytest.mark.parametrize("use_velocity", [True, False])
def test_tracker_gate_is_scipy_stats_chi_square_quantile(use_velocity):
    from scipy.stats import chi2

    from controller.tracking import Tracker, TrackingConfig
    from controller.vehicle import VehicleConfig

    cfg = TrackingConfig(use_velocity=use_velocity)
    tracker = Tracker(cfg, VehicleConfig())
    # to 2 ulp, no longer bit for bit: the gate is computed without scipy (controller.chi_square,
    # a quarter second of every run's imports); for 2 degrees of freedom the closed form
    # -2 log1p(-p) and scipy's numerical inverse differ in the last bit, and no result moved
    # (the golden master, PRF-001, is bit-identical)
    expected = chi2.ppf(cfg.gate_probability, 4 if use_velocity else 2)
    assert tracker._gate == pytest.approx(expected, rel=5e-16)
