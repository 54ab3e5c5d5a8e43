"""The reproduction report's rows and files, with a scripted stand-in for the closed loop."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from bench_fakes import GEOMETRY, BrakeWhenClose, FakeInputs, FakePlant

from mil.kpis import compute_kpis
from mil.loop import simulate
from mil.reproduce import PAPER_NUMBERS, PAPER_RUNS, comparison_rows, reproduce
from mil.runner import save_run
from mil.scenario import Scenario


def _fake_run(scenario: Scenario, out_dir: Path) -> dict:
    plant = FakePlant(v0=scenario.ego.speed)
    rec = simulate(scenario, plant, FakeInputs, BrakeWhenClose(45.0, 8.0), GEOMETRY)
    kpis = compute_kpis(scenario, rec, wall_time=0.5)
    save_run(out_dir, scenario, kpis, rec, GEOMETRY, plots=True)
    return kpis


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("reproduce")
    names = ("front-car-brake-low", "pedestrian-high", "oncoming")
    return reproduce(out, run=_fake_run, names=names), out


@pytest.mark.req("MIL-011")
def test_a_row_for_every_number_the_paper_reports(report) -> None:
    rep, _ = report
    keys = {(r["scenario"], r["quantity"]) for r in rep.rows}
    for n in PAPER_NUMBERS:
        if n.scenario in rep.results:
            assert (n.scenario, n.quantity) in keys
    for name in rep.results:
        assert (name, "collision") in keys and (name, "maneuver") in keys
    assert all(
        set(r) == {"scenario", "quantity", "paper", "ours", "unit", "note"} for r in rep.rows
    )
    row = next(r for r in rep.rows if r["quantity"] == "final_gap")
    assert row["paper"] == 4.1 and row["ours"] == rep.results["front-car-brake-low"]["final_gap"]
    assert row["note"].startswith(f"{row['ours'] - 4.1:+.3g} m")


@pytest.mark.req("MIL-011")
def test_differences_are_stated_in_the_notes() -> None:
    kpis = {"collision": True, "impact_speed": 3.0, "maneuver": "steer", "max_lateral_error": 0.2,
            "max_heading_error": 0.001, "trigger": {"L_b": 70.0, "L_s": 40.0, "L_w": 90.0,
            "ttc_inv": None}, "trigger_gap": 25.0, "max_abs_ay": 3.0,
            "thresholds_peak": {"L_w": 95.0, "L_b": 77.0, "L_s": 44.0}}  # fmt: skip
    rows = {r["quantity"]: r for r in comparison_rows({"front-car-brake-high": kpis})}
    assert rows["collision"]["note"] == "COLLISION at 3.00 m/s relative"
    assert rows["maneuver"]["note"] == "as the paper"
    assert rows["max_lateral_error"]["note"].startswith("EXCEEDS the paper's bound 0.1 m")
    assert rows["max_heading_error"]["note"].startswith("meets the paper's bound 0.01 rad")
    assert rows["L_b"]["note"].startswith("-5.7 m (-7.5 %)")
    assert rows["L_w"]["paper"] is None and rows["L_w"]["ours"] == 90.0
    low = {r["quantity"]: r for r in comparison_rows({"front-car-brake-low": kpis})}
    assert low["L_s_peak"]["ours"] == 44.0 and low["L_s_peak"]["note"].startswith("+1.7 m")
    braked = kpis | {"maneuver": "brake"}
    rows = {r["quantity"]: r for r in comparison_rows({"front-car-brake-high": braked})}
    assert rows["maneuver"]["note"] == "DIFFERS from the paper's steer"
    assert rows["max_lateral_error"]["note"] == "not applicable: the ego did not steer in this run"


@pytest.mark.req("MIL-011", "CA-SD-004", "CA-SD-005")
def test_nominal_threshold_rows_meet_table_3_front_car_and_explain_the_pedestrian_row(report):
    rep, _ = report
    rows = {(r["scenario"], r["quantity"]): r for r in rep.rows}
    lb, ls = rows["front-car-brake-low", "L_b_nominal"], rows["front-car-brake-low", "L_s_nominal"]
    assert abs(lb["ours"] - 75.7) <= 0.3 and abs(ls["ours"] - 42.3) <= 0.3
    ped = rows["pedestrian-high", "L_b_nominal"]
    # PAPER_NOTES: the printed formulas give about 79.6 m / 53.2 m for the pedestrian row.
    assert (
        abs(ped["ours"] - 79.6) < 0.5
        and abs(rows["pedestrian-high", "L_s_nominal"]["ours"] - 53.2) < 0.5
    )
    assert "cannot come out of the paper's printed formulas" in ped["note"]


@pytest.mark.req("MIL-011")
def test_report_files_show_each_figure(report) -> None:
    rep, out = report
    md = rep.markdown_path.read_text()
    page = rep.html_path.read_text()
    assert json.loads((out / "rows.json").read_text()) == rep.rows
    for name in rep.results:
        assert f"## {name}" in md and f"<h2>{name}</h2>" in page
    images = re.findall(r"\]\((runs/[^)]+\.png)\)", md) + re.findall(r"src='([^']+)'", page)
    assert len(images) == 2 * 3 * len(rep.results)
    for rel in images:
        assert (out / rel).is_file(), rel
    assert set(PAPER_RUNS) >= set(rep.results)
