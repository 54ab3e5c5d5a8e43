"""Executors: local workers and Dask give the same rows; broken runs are errors, not crashes.

These machinery tests run a closed-form stand-in (`campaign_numeric`) instead of the plant so
that 200 runs cost milliseconds; `test_campaign_scenario.py` runs the real loop end to end.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from campaign_numeric import kpis as expected_kpis

from mil.campaign.case import Case
from mil.campaign.execute import run_campaign
from mil.campaign.executors import DaskExecutor, LocalExecutor
from mil.campaign.jobs import FunctionJob
from mil.campaign.spec import load_campaign
from mil.campaign.store import Store
from mil.provenance import code_version

CAMPAIGN_200 = """
name = "numeric200"
runner = "{runner}"
[criteria]
collision = false
{faults}
[[sweep]]
name = "grid"
scenario = "stationary-high"
[sweep.grid]
"ego.speed" = {{ start = 10.0, stop = 28.0, step = 2.0 }}
gap = [20.0, 30.0, 40.0, 50.0, 60.0]
[[sweep]]
name = "lhs"
scenario = "stationary-high"
[sweep.sample]
method = "lhs"
n = 150
seed = 11
params = {{ "ego.speed" = [5.0, 35.0], gap = [10.0, 90.0], decel = [3.0, 9.0] }}
"""


def campaign_file(tmp_path: Path, faults: str = "", runner: str = "campaign_numeric:kpis") -> Path:
    path = tmp_path / "numeric.toml"
    path.write_text(CAMPAIGN_200.format(faults=faults, runner=runner))
    return path


def run_with(executor, path: Path, db: Path):
    campaign = load_campaign(str(path))
    store = Store(db)
    with executor:
        run_campaign(campaign, store, executor, None, stream=open("/dev/null", "w"))
    return campaign, store.rows()


@pytest.mark.req("CMP-004", "CMP-003")
def test_local_and_dask_local_give_identical_rows(tmp_path):
    path = campaign_file(tmp_path)
    job = FunctionJob("campaign_numeric:kpis")
    campaign, local = run_with(LocalExecutor(job, workers=2), path, tmp_path / "local.sqlite")
    _, dask = run_with(DaskExecutor(job, local_workers=2), path, tmp_path / "dask.sqlite")
    assert len(local) == 200
    assert [r.result() for r in local] == [r.result() for r in dask]
    # and the rows are the function's values, computed here in this process
    for row, case in zip(local, campaign.cases(), strict=True):
        assert row.params == case.overrides
        assert row.kpis == expected_kpis(case)
        assert row.verdict == ("fail" if row.kpis["collision"] else "pass")
        assert row.code_version == code_version()
    assert {r.verdict for r in local} == {"pass", "fail"}


@pytest.mark.req("CMP-003")
def test_each_worker_is_started_once_and_serves_many_runs():
    cases = [Case(i, "s", "x", (("ego.speed", 10.0 + i),), "paper") for i in range(12)]
    with LocalExecutor(FunctionJob("campaign_numeric:counted"), workers=2) as ex:
        served = [o.kpis["served_by_this_worker"] for _, o in ex.map(cases)]
        assert ex.worker_starts == 2
    # 12 runs on 2 processes: the per-process counters run 1..k in each, summing to 12
    assert max(served) >= 6
    assert sorted(served).count(1) == 2


FAULTS = """
[[sweep]]
name = "faults"
scenario = "stationary-high"
grid = {{ fault = {faults} }}
"""


@pytest.mark.req("CMP-005")
def test_runs_that_raise_hang_or_kill_their_worker_are_errors_and_the_rest_completes(tmp_path):
    faults = ["exit", "segfault", "abort", "raise", "hang", "exit"]
    sweep = FAULTS.format(faults=str(faults).replace("'", '"'))
    path = campaign_file(tmp_path, sweep, runner="campaign_faults:kpis")
    job = FunctionJob("campaign_faults:kpis")
    executor = LocalExecutor(job, workers=2, time_limit=3.0)
    campaign, rows = run_with(executor, path, tmp_path / "faults.sqlite")
    assert len(rows) == 206
    broken = [r for r in rows if r.sweep == "faults"]
    assert [r.verdict for r in broken] == ["error"] * 6
    messages = [r.error for r in broken]
    assert "worker process died" in messages[0] and "exit code 70" in messages[0]
    assert "SIGSEGV" in messages[1] and "Segmentation fault" in messages[1]
    assert "SIGABRT" in messages[2]
    assert messages[3].startswith("RuntimeError: injected fault: raise")
    assert "time limit of 3 s exceeded" in messages[4]
    assert all(r.kpis is None for r in broken)
    others = [r for r in rows if r.sweep != "faults"]
    assert all(r.verdict in ("pass", "fail") and r.error is None for r in others)
    # The faults come first, so each dead or killed worker had runs left and was replaced; only
    # the hung one may not be, when the other worker finished every run during its 3 s.
    assert 2 + 4 <= executor.worker_starts <= 2 + 5


@pytest.mark.req("CMP-005", "CMP-004")
def test_dask_scheduler_records_a_worker_killing_run_as_an_error(tmp_path):
    import logging

    from distributed import LocalCluster

    cases = [Case(i, "s", "x", (("ego.speed", 10.0 + i),), "paper") for i in range(6)]
    cases[2] = Case(2, "s", "x", (("fault", "exit"),), "paper")
    # an "existing" cluster, reached by its scheduler address as with --scheduler tcp://HOST:PORT
    with LocalCluster(
        n_workers=1, threads_per_worker=1, dashboard_address=None, silence_logs=logging.ERROR
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://")
        with DaskExecutor(FunctionJob("campaign_faults:kpis"), scheduler=address) as ex:
            outcomes = dict((c.run_id, o) for c, o in ex.map(cases))
            assert ex.workers == 1
    assert "exit code 70" in outcomes[2].error
    assert all(outcomes[i].kpis == expected_kpis(cases[i]) for i in (0, 1, 3, 4, 5))
