"""What the figures and files show: the top view names the ego and the actors, marks where the
interventions began, draws a corridor only for an evasion, keeps its time labels inside the axes;
the MF4 mode channel reads as the mode's name."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bench_fakes import GEOMETRY, BrakeWhenClose, FakeInputs, FakePlant

from controller.types import Mode
from mil.kpis import compute_kpis
from mil.loop import MODE_CODES, simulate
from mil.plots import topview_figure
from mil.results import read_csv
from mil.runner import run_scenario, save_run
from mil.scenario import load_scenario

README = Path(__file__).resolve().parents[1] / "README.md"


def _labels(fig) -> list[str]:  # noqa: ANN001
    return [t.get_text() for t in fig.axes[0].get_legend().get_texts()]


def _inside(fig) -> None:  # noqa: ANN001
    """Every time label the top view draws lies inside its axes (none reaches the title)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    box = ax.get_window_extent(renderer)
    labels = [a for a in ax.texts if a.get_text().endswith(" s") and a.get_visible()]
    assert labels
    for a in labels:
        if not a.get_window_extent(renderer).width:
            continue  # outside the x range: annotation_clip leaves it undrawn
        e = a.get_window_extent(renderer)
        assert box.x0 - 1 <= e.x0 and e.x1 <= box.x1 + 1, a.get_text()
        assert box.y0 - 1 <= e.y0 and e.y1 <= box.y1 + 1, a.get_text()


@pytest.mark.req("UX-020")
def test_topview_of_an_evasion_names_everyone_and_marks_the_steering(fmu_path: Path) -> None:
    r = run_scenario(load_scenario("pedestrian-high"), fmu_path=fmu_path, plots=False)
    fig = topview_figure(r.scenario, r.recording, r.geometry)
    labels = _labels(fig)
    assert "ego (sedan)" in labels and "pedestrian (pedestrian)" in labels
    assert "corridor" in labels and "first plan" in labels
    t_steer = r.kpis["trigger"]["t"]
    assert f"steering began (t = {t_steer:.2f} s)" in labels
    onset = [ln for ln in fig.axes[0].lines if ln.get_gid() == "onset-steering"]
    (x,), (y,) = onset[0].get_data()
    i = int(np.flatnonzero(r.timeseries["mode"] == MODE_CODES[Mode.STEER])[0])
    assert (x, y) == (r.timeseries["x_front"][i], r.timeseries["y"][i])
    _inside(fig)


@pytest.mark.req("UX-020")
def test_topview_of_a_braking_run_has_no_corridor(fmu_path: Path) -> None:
    r = run_scenario(load_scenario("stationary-low"), fmu_path=fmu_path, plots=False)
    assert r.kpis["maneuver"] == "brake"
    fig = topview_figure(r.scenario, r.recording, r.geometry)
    labels = _labels(fig)
    assert "corridor" not in labels and "first plan" not in labels
    assert "ego (sedan)" in labels and "obstacle (car)" in labels
    t_brake = r.kpis["trigger"]["t"]
    assert f"braking began (t = {t_brake:.2f} s)" in labels
    assert not any(lbl.startswith("steering began") for lbl in labels)
    _inside(fig)


@pytest.mark.req("UX-020")
def test_topview_marks_a_warning_before_the_braking(fmu_path: Path) -> None:
    r = run_scenario(load_scenario("front-car-brake-low"), fmu_path=fmu_path, plots=False)
    lead = r.kpis["warning_lead_time"]
    assert lead > 0.0
    labels = _labels(topview_figure(r.scenario, r.recording, r.geometry))
    warned = r.kpis["first_intervention"]["t"]
    assert f"warning began (t = {warned:.2f} s)" in labels
    assert f"braking began (t = {warned + lead:.2f} s)" in labels


@pytest.mark.req("UX-022")
def test_mf4_mode_reads_as_the_mode_name_and_units_are_documented(tmp_path: Path) -> None:
    asammdf = pytest.importorskip("asammdf", reason="the mdf extra is not installed")
    s = load_scenario("pedestrian-low")
    rec = simulate(s, FakePlant(v0=s.ego.speed), FakeInputs, BrakeWhenClose(50.0, 7.0), GEOMETRY)
    save_run(tmp_path, s, compute_kpis(s, rec, wall_time=0.1), rec, GEOMETRY, plots=False)
    codes = read_csv(tmp_path / "timeseries.csv")["mode"]
    assert {0.0, float(MODE_CODES[Mode.BRAKE])} <= set(codes.tolist())
    names = {code: mode.value for mode, code in MODE_CODES.items()}
    with asammdf.MDF(tmp_path / "timeseries.mf4") as mdf:
        raw = mdf.get("mode", raw=True)
        text = mdf.get("mode", raw=False)
        assert raw.conversion is not None
        assert np.array_equal(np.asarray(raw.samples, dtype=np.float64), codes)
        decoded = [v.decode() if isinstance(v, bytes) else str(v) for v in text.samples]
        assert decoded == [names[int(c)] for c in codes]
    readme = README.read_text(encoding="utf-8")
    assert "channels.json" in readme and "value-to-text" in readme
