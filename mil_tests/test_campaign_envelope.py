"""Built-in campaigns load and pass the scenario loader; the envelope bisection finds a known
threshold and resumes without re-running a probe."""

from __future__ import annotations

import io
import math

import pytest
from campaign_numeric import envelope_threshold

from mil.campaign import envelope
from mil.campaign.execute import run_campaign
from mil.campaign.executors import LocalExecutor
from mil.campaign.jobs import FunctionJob
from mil.campaign.spec import builtin_names, load_campaign
from mil.campaign.store import Store
from mil.scenario import load_scenario

G = 9.81
ENVELOPE = """
name = "env"
runner = "campaign_numeric:envelope"
[limits]
brake_dead_time = 0.35
brake_build_time = 0.3
steer_delay = 0.1
lateral_offset = 1.9
[envelope]
scenario = "stationary-high"
speeds = [5.0, 10.0, 20.0, 30.0]
frictions = [1.0, 0.3]
low_factor = 0.5
tolerance = 0.005
"""


def limit(v: float, mu: float) -> float:
    brake = v * (0.35 + 0.3 / 2) + v * v / (2 * mu * G)
    steer = v * 0.1 + v * math.sqrt(2 * 1.9 / (mu * G))
    return min(brake, steer)


@pytest.mark.req("CMP-010")
def test_builtin_campaigns_load_and_every_run_passes_the_scenario_loader():
    assert {"paper", "ncap-ccr", "envelope"} <= set(builtin_names())
    sizes = {}
    for name in ("paper", "ncap-ccr", "envelope"):
        campaign = load_campaign(name)
        if campaign.envelope is None:
            cases = campaign.cases()
        else:
            cells = envelope.results(campaign, [])
            cases = [envelope.probe(campaign, k, c) for k, c in enumerate(cells)]
        for case in cases:
            load_scenario(case.scenario, overrides=case.overrides)
        sizes[name] = len(cases)
    assert sizes == {"paper": 63, "ncap-ccr": 45, "envelope": 18}
    table3 = [
        c.overrides for c in load_campaign("paper").cases() if c.sweep == "front-car-brake-high"
    ]
    assert {
        "ego.speed": 25.0,
        "actor.lead.visible.gap": 26.0,
        "actor.lead.event.0.when.gap": 26.0,
    } in table3


class Interrupted(Exception):
    pass


class StopAfter:
    """An executor that stops the campaign after `n` runs, like a kill between two commits."""

    def __init__(self, inner: LocalExecutor, n: int):
        self.inner, self.n, self.workers = inner, n, inner.workers

    def map(self, cases):
        for item in self.inner.map(cases):
            if self.n == 0:
                raise Interrupted
            self.n -= 1
            yield item


@pytest.mark.req("CMP-010")
def test_envelope_bisection_finds_the_threshold_and_resumes(tmp_path):
    path = tmp_path / "env.toml"
    path.write_text(ENVELOPE)
    campaign = load_campaign(str(path))
    job = FunctionJob("campaign_numeric:envelope")
    store = Store(tmp_path / "env.sqlite")
    with LocalExecutor(job, workers=2) as ex:
        with pytest.raises(Interrupted):
            run_campaign(campaign, store, StopAfter(ex, 21), None, stream=io.StringIO())
        first = {r.run_id: r for r in store.rows()}
        assert len(first) == 21
        run_campaign(campaign, store, ex, None, stream=io.StringIO())
    rows = store.rows()
    assert all(first[r.run_id] == r for r in rows if r.run_id in first)
    # a fresh, uninterrupted search probes exactly the same runs
    fresh = Store(tmp_path / "fresh.sqlite")
    with LocalExecutor(job, workers=2) as ex:
        run_campaign(campaign, fresh, ex, None, stream=io.StringIO())
    assert [r.result() for r in rows] == [r.result() for r in fresh.rows()]

    table = envelope.table(campaign, rows)
    outcomes = set()
    for mu in (1.0, 0.3):
        for v in (5.0, 10.0, 20.0, 30.0):
            cell = table[f"{mu:g}"][f"{v:g}"]
            lim, threshold = limit(v, mu), envelope_threshold(v, mu)
            assert math.isclose(cell["gap_limit"], lim, rel_tol=1e-12)
            if threshold > 2.5 * lim:
                assert cell["gap_min"] is None and cell["ratio"] is None
                outcomes.add("beyond")
            elif threshold <= 0.5 * lim:
                assert cell["gap_min"] == pytest.approx(0.5 * lim)
                outcomes.add("below")
            else:
                assert threshold <= cell["gap_min"] <= threshold + 0.005 * lim
                assert cell["ratio"] == pytest.approx(cell["gap_min"] / lim)
                outcomes.add("bisected")
    assert outcomes == {"beyond", "bisected"}


@pytest.mark.req("CMP-010", "CMP-009")
def test_envelope_report_maps_the_probes_per_friction(tmp_path):
    from mil.campaign.report import outcome_maps, render

    path = tmp_path / "env.toml"
    path.write_text(ENVELOPE)
    campaign = load_campaign(str(path))
    store = Store(tmp_path / "env.sqlite")
    with LocalExecutor(FunctionJob("campaign_numeric:envelope"), workers=1) as ex:
        run_campaign(campaign, store, ex, None, stream=io.StringIO())
    panels = outcome_maps(campaign, store.rows())
    assert [(p.sweep, p.x, p.y, p.mu) for p in panels] == [
        ("envelope", "ego.speed", "actor.obstacle.visible.gap", 1.0),
        ("envelope", "ego.speed", "actor.obstacle.visible.gap", 0.3),
    ]
    assert sum(len(p.points) for p in panels) == len(store.rows())
    text = render(store)
    assert "<h2>Envelope</h2>" in text and "smallest gap avoided" in text
