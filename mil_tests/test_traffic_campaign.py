"""Issue 14: the built-in `traffic` campaign (generated, seeded) and a seeded 150-case sample of
it in closed loop: never worse than braking, no intervention in the false-positive family."""

from __future__ import annotations

import pytest

from mil.campaign.spec import load_campaign
from mil.runner import run_scenario
from mil.scenario import load_scenario
from mil.traffic_campaign import (
    CAMPAIGN_FILE,
    FALSE_POSITIVE_FAMILIES,
    ROBUSTNESS,
    campaign_text,
)
from mil.whatif.reference import worse_than_braking

FAMILIES = {
    "cut-in-left", "cut-in-right", "cut-out", "lead-braking", "stopped-mu1.0", "stopped-mu0.5",
    "stopped-mu0.3", "crossing-near-side", "crossing-far-side", "second-object-target-lane",
    "oncoming-drift", "adjacent-false-positive",
}  # fmt: skip
SAMPLE_EVERY = 14  # 2,100 cases / 14 = 150


def all_cases() -> list[tuple[str, str, dict]]:
    campaign = load_campaign("traffic")
    return [(s.label, s.scenario, dict(run)) for s in campaign.sweeps for run in s.runs]


CASES = all_cases()
SAMPLE = CASES[::SAMPLE_EVERY]


@pytest.mark.req("TRF-001")
def test_the_shipped_campaign_is_the_generators_output():
    assert CAMPAIGN_FILE.read_text(encoding="utf-8") == campaign_text()
    assert campaign_text() == campaign_text()  # seeded: the same text every time


@pytest.mark.req("TRF-001")
def test_the_campaign_covers_every_family_on_every_robustness_variant():
    campaign = load_campaign("traffic")
    assert {s.label for s in campaign.sweeps} == FAMILIES
    assert len(CASES) >= 2000 and len(SAMPLE) == 150
    for sweep in campaign.sweeps:
        variants = [
            (
                p["ego.vehicle"],
                p["road.friction_estimate"],
                p["sensor.latency"],
                p["sensor.dropout"],
            )
            for p in map(dict, sweep.runs)
        ]
        assert set(variants) == {r[1:] for r in ROBUSTNESS}, sweep.label
    for _, scenario, params in CASES:
        load_scenario(scenario, params)  # every case is a valid scenario


@pytest.mark.req("TRF-002")
@pytest.mark.parametrize(("family", "scenario", "params"), SAMPLE, ids=range(len(SAMPLE)))
def test_sampled_case_is_never_worse_than_braking(fmu_path, family, scenario, params):
    kpis = run_scenario(load_scenario(scenario, params), fmu_path=fmu_path, plots=False).kpis
    assert not worse_than_braking(kpis), (kpis["impact_speed"], kpis["ref_brake"])
    if family in FALSE_POSITIVE_FAMILIES:
        assert kpis["first_intervention"] is None, kpis["first_intervention"]
