"""KPI fixes of issue 19: no t = 0 settling sample in the accelerations, a true 0 for a car at
rest, a 0 s warning lead when the intervention comes unwarned, and the lateral error measured
from the plant's pose against the plan followed and against the first plan."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from bench_fakes import GEOMETRY, FakeInputs, FakePlant

from controller.types import ActuatorCommand, ControllerInput, Diagnostics, Mode, Plan
from mil.kpis import compute_kpis
from mil.loop import Recording, simulate
from mil.runner import run_scenario
from mil.scenario import load_scenario


def _line(x0: float, x1: float, y0: float, y1: float, side: int = 1) -> Plan:
    x = np.linspace(x0, x1, 101)
    y = np.linspace(y0, y1, 101)
    z = np.zeros_like(x)
    return Plan(x / 20.0, x, y, z, z, z, z, side, y - 2.0, y + 2.0)


class SlopedThenLevel:
    """Steers from t = 0.5 s (the command stays 0, so the fake plant drives straight on y = 0):
    first a plan rising 1 % from the ego's CG at 0.5 s, from 0.51 s a replan 0.03 m to the left.
    Its own diagnostics report a lateral error of 5 m, which must not be taken."""

    def __init__(self) -> None:
        self.first = _line(7.8, 107.8, 0.0, 1.0)  # CG at t = 0.5: -2.2 + 20 * 0.5 = 7.8 m
        self.level = _line(0.0, 200.0, 0.03, 0.03)

    def step(self, inp: ControllerInput) -> tuple[ActuatorCommand, Diagnostics]:
        t = inp.ego.t
        if t < 0.5 - 1e-9:
            return ActuatorCommand(0.0, 0.0, 0.0), Diagnostics(Mode.NORMAL, "")
        plan = self.first if t < 0.51 - 1e-9 else self.level
        diag = Diagnostics(Mode.STEER, "", plan=plan, lateral_error=5.0, heading_error=0.0)
        return ActuatorCommand(0.0, 0.0, 0.0), diag


@pytest.mark.req("UX-010")
def test_lateral_error_from_the_pose_against_the_followed_and_the_first_plan() -> None:
    s = replace(load_scenario("oncoming"), duration=2.0)
    rec = simulate(s, FakePlant(v0=20.0), FakeInputs, SlopedThenLevel(), GEOMETRY)
    k = compute_kpis(s, rec, wall_time=0.0)
    assert np.all(rec.data["y"] == 0.0)
    # followed: 0 at t = 0.5 (on the sloped plan's start), then 0.03 m from the level replan
    assert k["max_lateral_error"] == pytest.approx(0.03, abs=1e-12)
    # first plan: at t = 2.0 the CG is 30 m along; the line y = 0.01 (x - 7.8) is at 0.3 m,
    # and the distance normal to it is 0.3 / sqrt(1 + 0.01^2)
    assert k["max_lateral_error_first_plan"] == pytest.approx(0.3 / math.sqrt(1.0001), rel=1e-9)


@pytest.mark.req("UX-010")
def test_a_run_that_never_steered_has_no_lateral_error() -> None:
    s = replace(load_scenario("oncoming"), duration=0.5)  # NORMAL only up to 0.5 s
    rec = simulate(s, FakePlant(v0=20.0), FakeInputs, SlopedThenLevel(), GEOMETRY)
    k = compute_kpis(s, rec, wall_time=0.0)
    assert k["max_lateral_error"] == 0.0 and k["max_lateral_error_first_plan"] == 0.0


def _with(rec: Recording, **columns: np.ndarray) -> Recording:
    return replace(rec, data={**rec.data, **columns})


@pytest.mark.req("UX-009")
def test_the_t0_sample_does_not_count_and_rest_is_zero() -> None:
    s = replace(load_scenario("oncoming"), duration=1.0)
    rec = simulate(s, FakePlant(v0=20.0), FakeInputs, SlopedThenLevel(), GEOMETRY)
    ax = np.zeros_like(rec.data["ax"])
    ax[0] = -0.1529296875  # the plant's settling into its start state
    vx = np.full_like(ax, 20.0)
    vx[-1] = 5e-324  # the smallest denormal: a car at rest
    k = compute_kpis(s, _with(rec, ax=ax, vx=vx, vy=np.zeros_like(ax)), wall_time=0.0)
    assert k["max_abs_ax"] == 0.0 and k["max_decel"] == 0.0
    assert k["final_speed"] == 0.0 and math.copysign(1.0, k["final_speed"]) == 1.0
    ax[5] = -3.0
    k = compute_kpis(s, _with(rec, ax=ax), wall_time=0.0)
    assert k["max_abs_ax"] == 3.0 and k["max_decel"] == 3.0


@pytest.mark.req("UX-009")
def test_real_runs_report_the_fixed_kpis(fmu_path) -> None:  # noqa: ANN001
    brake = run_scenario(load_scenario("stationary-low"), fmu_path=fmu_path, plots=False).kpis
    assert brake["final_speed"] == 0.0  # it comes to rest (was 1e-323)
    assert brake["warning_lead_time"] == 0.0  # braking started unwarned (was null)
    steer = run_scenario(load_scenario("stationary-high"), fmu_path=fmu_path, plots=False).kpis
    assert steer["maneuver"] == "steer" and steer["warning_lead_time"] == 0.0
    # a steering run without braking (the stationary evasion brakes since issue 14, TRF-031):
    # the longitudinal acceleration is drag compensation only (was 0.153 at t = 0)
    calm = run_scenario(load_scenario("oncoming"), fmu_path=fmu_path, plots=False).kpis
    assert calm["maneuver"] == "steer"
    assert calm["max_abs_ax"] < 0.1 and calm["max_decel"] < 0.1
    # the run: tracking its replans to 0.03 m, its path ends 1.3 m from its first plan
    fcb = run_scenario(load_scenario("front-car-brake-high"), fmu_path=fmu_path, plots=False).kpis
    assert fcb["max_lateral_error"] < 0.1 and fcb["max_lateral_error_first_plan"] > 1.0
