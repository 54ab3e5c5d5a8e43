"""End to end on the real loop: campaign rows equal single runs on a fresh Plant, on both
executors, with the Plant reused across runs in each worker; `mil campaign rerun` re-runs one."""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from mil.campaign.execute import run_campaign
from mil.campaign.executors import DaskExecutor, LocalExecutor
from mil.campaign.jobs import ScenarioJob, _local_fmu, file_hash
from mil.campaign.spec import load_campaign
from mil.campaign.store import Store
from mil.runner import run_scenario
from mil.scenario import load_scenario

CAMPAIGN = """
name = "real"
criteria = { collision = false }
[[sweep]]
scenario = "front-car-brake-high"
set = { duration = 5.0 }
grid = { "ego.speed" = [24.0, 25.0, 26.0] }
"""


@pytest.mark.req("CMP-011", "CMP-004", "CMP-003")
def test_campaign_rows_equal_fresh_single_runs_on_either_executor(tmp_path, fmu_path):
    path = tmp_path / "real.toml"
    path.write_text(CAMPAIGN)
    campaign = load_campaign(str(path))
    job = ScenarioJob.for_fmu(fmu_path)
    local, dask = Store(tmp_path / "local.sqlite"), Store(tmp_path / "dask.sqlite")
    with LocalExecutor(job, workers=1) as ex:  # one worker: its Plant serves all three runs
        run_campaign(campaign, local, ex, job.fmu_hash, stream=io.StringIO())
        assert ex.worker_starts == 1
    # the Dask workers get the FMU with the job, as on a cluster without a shared file system
    shipped = dataclasses.replace(job, fmu_path=str(tmp_path / "elsewhere" / "VehiclePlant.fmu"))
    with DaskExecutor(shipped, local_workers=1) as ex:
        run_campaign(campaign, dask, ex, job.fmu_hash, stream=io.StringIO())
    assert [r.result() for r in local.rows()] == [r.result() for r in dask.rows()]
    for row, case in zip(local.rows(), campaign.cases(), strict=True):
        single = run_scenario(
            load_scenario(case.scenario, overrides=case.overrides), fmu_path=fmu_path
        )
        timings = ("wall_time", "cpu_time")
        direct = json.loads(json.dumps({k: v for k, v in single.kpis.items() if k not in timings}))
        assert row.kpis == direct
        assert row.fmu_hash == file_hash(fmu_path) and row.verdict in ("pass", "fail")

    out = tmp_path / "rerun"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "mil.cli",
            "campaign",
            "rerun",
            str(local.path),
            "1",
            "--out",
            str(out),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout)
    assert printed["params"] == {"duration": 5.0, "ego.speed": 25.0}
    rerun = {k: v for k, v in printed["kpis"].items() if k != "wall_time"}
    assert rerun == local.rows()[1].kpis | {
        k: v for k, v in rerun.items() if k not in local.rows()[1].kpis
    }
    assert (out / "kpis.json").is_file()
    assert any(out.glob("*.png")) or any(out.glob("**/*.png"))


@pytest.mark.req("CMP-003")
def test_a_worker_without_the_fmu_writes_the_shipped_copy_once(tmp_path):
    data = b"not really an FMU, but bytes with a hash"
    digest = hashlib.sha256(data).hexdigest()
    path = Path(_local_fmu(str(tmp_path / "missing.fmu"), digest, data))
    assert path.read_bytes() == data and path.name.startswith(digest[:16])
    with pytest.raises(Exception, match="carries no copy"):
        _local_fmu(str(tmp_path / "missing.fmu"), "0" * 64, data)


CAMPAIGN_200 = """
name = "real-200"
criteria = { collision = false }
[[sweep]]
scenario = "stationary-low"
set = { duration = 2.0 }
[sweep.grid]
"ego.speed" = { start = 15.0, stop = 34.0, step = 1.0 }
"road.friction" = [0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
"""


@pytest.mark.req("CMP-004")
def test_a_200_run_scenario_campaign_gives_identical_rows_local_and_on_dask(tmp_path, fmu_path):
    """Issue 8 acceptance 1 on the real loop (2 s runs keep it cheap): two local worker
    processes against `--dask-local 2`."""
    path = tmp_path / "real-200.toml"
    path.write_text(CAMPAIGN_200)
    campaign = load_campaign(str(path))
    assert len(campaign.cases()) == 200
    job = ScenarioJob.for_fmu(fmu_path)
    local, dask = Store(tmp_path / "local.sqlite"), Store(tmp_path / "dask.sqlite")
    with LocalExecutor(job, workers=2) as ex:
        run_campaign(campaign, local, ex, job.fmu_hash, stream=io.StringIO())
    with DaskExecutor(job, local_workers=2) as ex:
        run_campaign(campaign, dask, ex, job.fmu_hash, stream=io.StringIO())
    rows_local, rows_dask = local.rows(), dask.rows()
    assert len(rows_local) == len(rows_dask) == 200
    assert all(r.error is None for r in rows_local)
    assert [r.result() for r in rows_local] == [r.result() for r in rows_dask]
