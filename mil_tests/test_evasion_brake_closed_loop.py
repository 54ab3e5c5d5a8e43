"""Issue 14 (task S, TRF-031) on the plant: an evasion around a stopped car brakes from its
start, so a second stopped car revealed in the target lane during it is met no faster than full
braking from the trigger would meet it (`ref_brake` + 1 m/s, `mil.whatif.reference`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.types import Mode
from mil.loop import MODE_CODES
from mil.runner import run_scenario
from mil.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parent / "scenarios" / "second-car-behind-stopped.toml"
STEER = MODE_CODES[Mode.STEER]


@pytest.mark.req("TRF-031", "TRF-007")
def test_second_car_behind_a_stopped_car_is_met_no_faster_than_braking(fmu_path):
    r = run_scenario(load_scenario(SCENARIO), fmu_path=fmu_path, plots=False)
    k, d = r.kpis, r.timeseries
    steer = np.flatnonzero(d["mode"] == STEER)
    seen = np.flatnonzero(d["second.detected"] > 0.5)
    assert steer.size and seen.size and d["t"][seen[0]] > d["t"][steer[0]]  # revealed mid-evasion
    # the evasion itself brakes: before the reveal the demand is near mu g (1.0 x 9.81 m/s^2,
    # the circle's whole rest while the lateral build-up is small)
    before = steer[steer < seen[0]]
    assert before.size and d["a_target"][before].min() < -0.9 * 9.81
    ref = k["ref_brake"]
    assert ref["basis"] == "trigger"
    assert (k["impact_speed"] if k["collision"] else 0.0) <= ref["impact_speed"] + 1.0
