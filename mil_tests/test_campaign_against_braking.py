"""The per-family table of a campaign report: counts against braking and the evasions' clearance
(issue 14, acceptance 1 and 4), checked on hand-made KPI rows whose counts are known."""

from __future__ import annotations

import pytest

from mil.campaign.against_braking import per_sweep

BRAKE_AVOIDS = {"collision": False, "impact_speed": 0.0}


def _run(
    maneuver: str, *, hit: float | None = None, ref_hit: float | None = None, gap: float = 2.0
):
    """KPIs of one run: its manoeuvre, impact speed (None: no collision), the braking branch's."""
    ref = BRAKE_AVOIDS if ref_hit is None else {"collision": True, "impact_speed": ref_hit}
    acting = maneuver in ("brake", "steer", "precrash")
    return {
        "maneuver": maneuver,
        "trigger": {"t": 1.0} if acting else None,
        "collision": hit is not None,
        "impact_speed": hit or 0.0,
        "min_distance": 0.0 if hit is not None else gap,
        "ref_brake": {**ref, "at": 1.0, "basis": "trigger"} if acting else None,
    }


@pytest.mark.req("TRR-001")
def test_each_family_counts_worse_collisions_interventions_and_clearance():
    rows = [
        ("cut-in", _run("steer", gap=0.3)),
        ("cut-in", _run("steer", gap=0.9)),
        ("cut-in", _run("steer", gap=1.5)),
        ("cut-in", _run("brake", hit=3.0, ref_hit=2.5)),  # within the 1 m/s tolerance: not worse
        ("cut-in", _run("steer", hit=6.0, ref_hit=4.0)),  # 2 m/s harder than braking: worse
        ("false-positive", _run("none")),
        ("false-positive", _run("warn")),
    ]
    cut_in, false_positive, every = per_sweep(rows)
    assert (cut_in.sweep, cut_in.runs, cut_in.with_reference) == ("cut-in", 5, 5)
    assert (cut_in.worse, cut_in.collisions, cut_in.interventions) == (1, 2, 5)
    assert cut_in.evasions == 4
    # the evasions pass at 0.3, 0.9, 1.5 and 0 m (the colliding one): median (0.3 + 0.9) / 2
    assert cut_in.clearance_median == pytest.approx(0.6)
    assert cut_in.clearance_below_aim == 2  # 0.3 and 0 m
    assert (false_positive.interventions, false_positive.warnings_only) == (0, 1)
    assert false_positive.clearance_median is None
    assert (every.sweep, every.runs, every.worse, every.interventions) == ("all", 7, 1, 5)


@pytest.mark.req("TRR-001")
def test_a_count_whose_kpi_is_not_kept_is_unknown_not_zero():
    # a campaign whose `kpis` list keeps only the collision: interventions cannot be counted
    (only,) = per_sweep([("cut-in", {"collision": True, "impact_speed": 5.0})])
    assert only.collisions == 1
    assert only.interventions is None and only.evasions is None
    assert only.clearance_below_aim is None
