"""Acceptance on the whole closed loop (plant FMU + controller): the paper's seven runs.

Issue 6 acceptance 1 (no collision, the paper's manoeuvre, final gap, tracking), 2 (bit-identical
files) and 4 (an imperfect sensor). The expected manoeuvres and bounds are typed here from the
paper (Chen, Wang, Hua, Liu, "Multi-level decision framework collision avoidance algorithm in
emergency scenarios", section 4), not taken from `mil.reproduce`: high collision risk is avoided
by emergency steering, low risk by braking (4.1-4.3); while steering the lateral deviation is
"less than 0.1 m" and the heading deviation within 0.01 rad (front car, 4.1.1), 0.015 rad
(pedestrian, 4.2.1) and 0.005 rad (oncoming, 4.3). The stationary run is not simulated in the
paper, so it has no printed bound; until issue 14 it took the front car's. Since issue 14 its
evasion brakes with the friction circle's rest (TRF-031), which no paper run does, and the plant's
rear axle then slips (0.12 m, 0.022 rad); it is held instead to the clearance issue 14 aims for.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from path_geometry import ALONGSIDE, PathErrors, dense_path, path_errors

from controller.types import Mode
from mil.loop import MODE_CODES
from mil.runner import RunResult, run_scenario
from mil.scenario import load_scenario

# The paper's manoeuvre per Table 3 run (section 4: high risk steers, low risk brakes).
PAPER_MANEUVER = {
    "stationary-high": "steer",
    "stationary-low": "brake",
    "front-car-brake-high": "steer",
    "front-car-brake-low": "brake",
    "pedestrian-high": "steer",
    "pedestrian-low": "brake",
    "oncoming": "steer",
}
PAPER_RUNS = tuple(PAPER_MANEUVER)
LATERAL_BOUND = 0.1  # m, sections 4.1.1, 4.2.1, 4.3
HEADING_BOUND = {"front-car-brake-high": 0.01, "pedestrian-high": 0.015, "oncoming": 0.005}
FINAL_GAP = 4.1  # m, section 4.1.2: front car, low risk, gap at the end of braking
NOISY_SENSOR = {"sensor.noise_position": 0.3, "sensor.latency": 0.05, "sensor.dropout": 0.1}
STEERING_RUNS = [n for n in PAPER_RUNS if PAPER_MANEUVER[n] == "steer"]
BOUNDED_RUNS = [n for n in STEERING_RUNS if n != "stationary-high"]  # the paper's printed bounds
CLEARANCE_AIM = 0.5  # m, issue 14: evasions aim for at least 0.5 m lateral clearance
BRAKING_RUNS = [n for n in PAPER_RUNS if PAPER_MANEUVER[n] == "brake"]


@pytest.fixture(scope="module")
def plant(fmu_path: Path):
    from models.plant import Plant

    return Plant(fmu_path, vehicle="sedan")


@pytest.fixture(scope="module")
def paper(plant) -> dict[str, RunResult]:
    return {n: run_scenario(load_scenario(n), plant=plant, plots=False) for n in PAPER_RUNS}


@pytest.mark.req("MIL-007")
@pytest.mark.parametrize("name", PAPER_RUNS)
def test_no_collision_with_the_papers_manoeuvre(paper, name: str) -> None:
    k = paper[name].kpis
    assert k["collision"] is False, k["contact"]
    assert k["maneuver"] == PAPER_MANEUVER[name]
    assert k["min_distance"] > 0.0


@pytest.mark.req("MIL-007")
@pytest.mark.parametrize("name", BRAKING_RUNS)
def test_low_risk_brakes_at_4_then_7_to_standstill(paper, name: str) -> None:
    d = paper[name].timeseries
    mode = d["mode"]
    brake, full = mode == MODE_CODES[Mode.BRAKE], mode == MODE_CODES[Mode.FULL_BRAKE]
    assert brake.any() and full.any()
    assert np.argmax(brake) < np.argmax(full)  # 4 m/s^2 first
    assert np.all(d["a_target"][brake] == pytest.approx(-4.0, abs=0.05))
    # near rest (below 0.5 m/s) the controller may hand over to a standstill hold
    moving = np.hypot(d["vx"], d["vy"]) >= 0.5
    assert np.all(d["a_target"][full & moving] == pytest.approx(-7.0, abs=0.05))
    assert not (mode == MODE_CODES[Mode.STEER]).any()
    stop_gap = paper[name].kpis["stop_gap"]
    assert stop_gap is not None and stop_gap > 0.0  # comes to rest before the obstacle


@pytest.mark.req("MIL-007")
@pytest.mark.parametrize("name", STEERING_RUNS)
def test_high_risk_steers(paper, name: str) -> None:
    k = paper[name].kpis
    assert k["trigger"]["mode"] == "steer"
    if name != "oncoming":
        assert k["trigger"]["gap"] <= k["trigger"]["L_s"]  # braking could not avoid it


@pytest.mark.req("MIL-007")
def test_oncoming_warns_then_steers_at_ttc_inv_half(paper) -> None:
    k = paper["oncoming"].kpis
    assert k["first_intervention"]["mode"] == "warn"
    assert k["trigger"]["mode"] == "steer" and k["trigger"]["ttc_inv"] >= 0.5
    # 33.4 m/s closing: 66.8 m at TTC^-1 = 0.5; one 10 ms cycle is 0.33 m, tracking lag a few
    assert 62.0 <= k["trigger"]["gap"] <= 66.8
    assert k["warning_lead_time"] > 0.5


def d_safe(speed: float) -> float:
    """Eq. (3) of the paper, v in m/s (PAPER_NOTES): the gap the braking aims to leave."""
    return max(0.2364 * speed + 1.6109, 3.6)


@pytest.mark.req("MIL-008")
def test_front_car_low_risk_final_gap(paper) -> None:
    """Full braking starts at L <= L_s, which leaves D_safe at the speed of that cycle when the
    brake acts as the delays in L_s assume (the plant's are the same, 0.35 s and 0.3 s): the
    final gap is D_safe(v at the switch) to within 1 m: one 10 ms cycle at the closing speed
    (0.1-0.2 m), the tracker's lag on the lead's deceleration in L_s and the 4 m/s^2 braking
    already under way at the switch. D_safe lies between its 3.6 m floor and 7.5 m at 25 m/s;
    the paper's 4.1 m is inside that band, which is the tightest bound the paper allows."""
    run = paper["front-car-brake-low"]
    final = run.kpis["final_gap"]
    d = run.timeseries
    switch = int(np.argmax(d["mode"] == MODE_CODES[Mode.FULL_BRAKE]))
    assert switch > 0
    assert d_safe(0.0) <= FINAL_GAP <= d_safe(25.0)
    assert d_safe(0.0) <= final <= d_safe(25.0)
    assert abs(final - d_safe(float(d["vx"][switch]))) < 1.0


@pytest.mark.req("MIL-009")
@pytest.mark.parametrize("name", BOUNDED_RUNS)
def test_tracking_while_steering(paper, name: str) -> None:
    k = paper[name].kpis
    assert k["max_lateral_error"] < LATERAL_BOUND
    assert k["max_heading_error"] < HEADING_BOUND.get(name, HEADING_BOUND["front-car-brake-high"])


def _independent_errors(run: RunResult) -> PathErrors:
    """The plant CG's errors at every recorded steering sample against the plan in force then
    (the last one recorded at or before the sample), from the recorded plant x, y, yaw and the
    plan's (t, x, y) samples only; never the controller's diagnostics."""
    d = run.timeseries
    steering = np.flatnonzero(d["mode"] == MODE_CODES[Mode.STEER])
    assert steering.size > 0
    since = np.array([t for t, _ in run.plans])
    active = np.searchsorted(since, d["t"][steering], side="right") - 1
    assert np.all(active >= 0), "steering before any plan was recorded"
    parts = []
    for i in np.unique(active):
        rows = steering[active == i]
        path = dense_path(run.plans[i][1])
        parts.append(path_errors(*path, d["x"][rows], d["y"][rows], d["yaw"][rows]))
    return PathErrors(
        np.concatenate([p.lateral for p in parts]),
        np.concatenate([p.heading for p in parts]),
        np.concatenate([p.past_end for p in parts]),
    )


@pytest.mark.req("MIL-009")
def test_the_braking_stationary_evasion_keeps_the_clearance_aim(paper) -> None:
    k = paper["stationary-high"].kpis
    assert not k["collision"] and k["maneuver"] == "steer"
    assert k["min_distance"] >= CLEARANCE_AIM


@pytest.mark.req("MIL-009")
@pytest.mark.parametrize("name", BOUNDED_RUNS)
def test_independent_tracking_while_steering(paper, name: str) -> None:
    errors = _independent_errors(paper[name])
    assert errors.past_end.max() < ALONGSIDE, errors.past_end.max()  # distances are lateral
    assert np.abs(errors.lateral).max() < LATERAL_BOUND
    bound = HEADING_BOUND.get(name, HEADING_BOUND["front-car-brake-high"])
    assert np.abs(errors.heading).max() < bound


@pytest.mark.req("MIL-002")
def test_same_run_twice_gives_identical_files(plant, tmp_path: Path) -> None:
    s = load_scenario("front-car-brake-high", NOISY_SENSOR)
    for run in ("a", "b"):
        run_scenario(s, plant=plant, out_dir=tmp_path / run, plots=False)
    for f in ("kpis.json", "timeseries.csv"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


@pytest.mark.req("MIL-010")
@pytest.mark.parametrize("name", PAPER_RUNS)
def test_imperfect_sensor_still_avoids_the_collision(plant, name: str) -> None:
    k = run_scenario(load_scenario(name, NOISY_SENSOR), plant=plant, plots=False).kpis
    assert k["collision"] is False, k["contact"]


@pytest.mark.req("MIL-012")
def test_closed_loop_bench_section_reports_the_rtf() -> None:
    import inspect

    from mil.benchmarks import closed_loop

    # the section's default is the paper's seven runs; one is enough to check what it reports
    assert inspect.signature(closed_loop.run).parameters["names"].default is None
    section = closed_loop.run(("oncoming",))
    figures = section["oncoming"]
    assert figures["rtf"] == pytest.approx(figures["sim_time"] / figures["wall_time"])
    assert figures["sim_time"] == pytest.approx(10.0) and figures["collision"] is False


DESIGN_KEYS = {
    "collision", "impact_speed", "min_distance", "final_gap", "maneuver", "first_intervention",
    "max_abs_ax", "max_abs_ay", "max_lateral_error", "max_heading_error", "max_steer_rate",
    "final_speed", "sim_time", "wall_time",
}  # fmt: skip


@pytest.mark.req("MIL-004", "MIL-005")
def test_mil_run_json_prints_the_design_keys(
    fmu_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    from mil.cli import main

    out = tmp_path / "run"
    assert main(["run", "oncoming", "--json", "--no-plots", "--out", str(out)]) == 0
    kpis = json.loads(capsys.readouterr().out)
    assert DESIGN_KEYS <= set(kpis)
    assert kpis["maneuver"] in {"none", "warn", "brake", "steer", "precrash", "driver"}
    assert set(kpis["first_intervention"]) == {"t", "mode", "gap"}
    saved = json.loads((out / "kpis.json").read_text())
    assert saved == {k: v for k, v in kpis.items() if k != "wall_time"}
    assert load_scenario(out / "scenario.toml") == load_scenario("oncoming")
