"""A parameterised CCRs/CCRm/CCRb family with vehicle and maneuver catalogs and a
ParameterValueDistribution, written with scenariogeneration: each combination runs with the
target's motion as worked out by hand, and `mil campaign run` runs one case per combination."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest
from scenariogeneration import xosc

from mil.cli import main
from mil.openscenario.distribution import load_distribution
from mil.runner import run_scenario
from mil.scenario import load_scenario
from mil_tests import xosc_builders as b

TOL = 0.05
# EgoSpeedKmh, TargetSpeedKmh, Gap (target rear to ego front), Decel, BrakeTime
CASES = {
    "CCRs": (30.0, 0.0, 37.5, 6.0, 100.0),
    "CCRm": (50.0, 20.0, 37.5, 6.0, 100.0),
    "CCRb": (50.0, 50.0, 12.0, 6.0, 1.0),
}
NAMES = ("EgoSpeedKmh", "TargetSpeedKmh", "Gap", "Decel", "BrakeTime")


def _catalogs(folder: Path) -> None:
    folder.mkdir()
    gvt = b.car("GVT", length=4.5)
    gvt.add_parameter(xosc.Parameter("TargetWidth", xosc.ParameterType.double, "1.82"))
    gvt.boundingbox.boundingbox.width = "$TargetWidth"
    gvt.dump_to_catalog(str(folder / "vehicles.xosc"), "VehicleCatalog", "targets", "tests")
    brake = xosc.Maneuver("TargetBrake")
    brake.add_parameter(xosc.Parameter("Decel", xosc.ParameterType.double, "4.0"))
    brake.add_parameter(xosc.Parameter("BrakeTime", xosc.ParameterType.double, "1.0"))
    dyn = xosc.TransitionDynamics(xosc.DynamicsShapes.linear, xosc.DynamicsDimension.rate, "$Decel")
    at = xosc.ValueTrigger(
        "brake-time",
        0,
        xosc.ConditionEdge.none,
        xosc.SimulationTimeCondition("$BrakeTime", xosc.Rule.greaterOrEqual),
    )
    brake.add_event(b.event("brake", at, xosc.AbsoluteSpeedAction(0.0, dyn)))
    brake.dump_to_catalog(str(folder / "maneuvers.xosc"), "ManeuverCatalog", "maneuvers", "tests")


def _family(tmp_path: Path) -> tuple[Path, Path]:
    road = b.write_road(tmp_path / "road.xodr")
    _catalogs(tmp_path / "catalogs")
    params = xosc.ParameterDeclarations()
    for name, value in zip(NAMES, CASES["CCRs"], strict=True):
        params.add_parameter(xosc.Parameter(name, xosc.ParameterType.double, str(value)))
    ents = xosc.Entities()
    ents.add_scenario_object("Ego", b.ego_vehicle())
    target = xosc.CatalogReference("VehicleCatalog", "GVT")
    target.add_parameter_assignment("TargetWidth", "1.9")
    ents.add_scenario_object("target", target)
    init = xosc.Init()
    init.add_init_action("Ego", xosc.TeleportAction(xosc.WorldPosition(0, 0, 0, 0)))
    init.add_init_action("Ego", b.step_speed("${$EgoSpeedKmh / 3.6}"))
    x_target = "${$Gap + 3.8 + 4.5 / 2}"  # its centre: ego front (3.8) + gap + half its length
    init.add_init_action("target", xosc.TeleportAction(xosc.WorldPosition(x_target, 0, 0, 0)))
    init.add_init_action("target", b.step_speed("${$TargetSpeedKmh / 3.6}"))
    ref = xosc.CatalogReference("ManeuverCatalog", "TargetBrake")
    ref.add_parameter_assignment("Decel", "$Decel")
    ref.add_parameter_assignment("BrakeTime", "$BrakeTime")
    group = xosc.ManeuverGroup("target-group")
    group.add_actor("target")
    group.add_maneuver(ref)
    start = xosc.ValueTrigger(
        "start",
        0,
        xosc.ConditionEdge.none,
        xosc.SimulationTimeCondition(0, xosc.Rule.greaterOrEqual),
    )
    act = xosc.Act("act", start)
    act.add_maneuver_group(group)
    story = xosc.Story("story")
    story.add_act(act)
    catalog = xosc.Catalog()
    catalog.add_catalog("VehicleCatalog", "catalogs")
    catalog.add_catalog("ManeuverCatalog", "catalogs")
    scenario = b.write_scenario(
        tmp_path / "ccr.xosc", ents, init, [story], 7.0, road.name, params, catalog
    )
    multi = xosc.DeterministicMultiParameterDistribution()
    for values in CASES.values():
        s = xosc.ParameterValueSet()
        for name, value in zip(NAMES, values, strict=True):
            s.add_parameter(name, str(value))
        multi.add_value_set(s)
    det = xosc.Deterministic()
    det.add_multi_distribution(multi)
    pvd = xosc.ParameterValueDistribution("CCR family", "tests", scenario.name, det, 2)
    pvd.write_xml(str(tmp_path / "ccr-family.xosc"))
    return scenario, tmp_path / "ccr-family.xosc"


def _expected_x(t: np.ndarray, gap: float, v: float, decel: float, t_brake: float) -> np.ndarray:
    """The target's centre, bench frame, by hand: constant speed, then braking to standstill."""
    x0 = gap + 2.25
    tau = np.clip(t - t_brake, 0.0, v / decel)
    return x0 + v * np.minimum(t, t_brake) + v * tau - 0.5 * decel * tau**2


@pytest.mark.req("OSC-003")
def test_ccr_family_with_catalogs_and_a_distribution(tmp_path: Path) -> None:
    scenario, pvd = _family(tmp_path)
    campaign = load_distribution(pvd)
    cases = campaign.cases()
    assert len(cases) == 3
    for case, (label, values) in zip(cases, CASES.items(), strict=True):
        assert case.overrides == {f"param.{n}": v for n, v in zip(NAMES, values, strict=True)}
        s = load_scenario(case.scenario, case.overrides)
        ego_kmh, target_kmh, gap, decel, t_brake = values
        assert s.ego.speed == pytest.approx(ego_kmh / 3.6, abs=1e-12), label
        target = s.actor("target")
        assert (target.length, target.width) == (4.5, 1.9)  # the assignment beat the default
        ts = run_scenario(s, plots=False).timeseries
        v = target_kmh / 3.6
        expected = _expected_x(ts["t"], gap, v, decel, t_brake)
        assert np.max(np.abs(ts["target.x"] - expected)) < TOL, label
        assert np.max(np.abs(ts["target.y"])) < 1e-12
        assert ts["target.gap"][0] == pytest.approx(gap, abs=1e-9)


@pytest.mark.req("OSC-003")
def test_campaign_run_of_a_parameter_value_distribution(tmp_path: Path) -> None:
    _, pvd = _family(tmp_path)
    db = tmp_path / "ccr.sqlite"
    assert main(["campaign", "run", str(pvd), "--workers", "1", "--db", str(db)]) == 0
    with sqlite3.connect(db) as con:
        rows = con.execute("SELECT params, verdict FROM run ORDER BY run_id").fetchall()
    assert len(rows) == 3
    assert all("param.EgoSpeedKmh" in r[0] for r in rows)
