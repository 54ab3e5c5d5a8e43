"""Issue 14, the second-object family on the plant: a car revealed in the target lane during an
evasion is met no faster than full braking from the same trigger would meet the first.

The yardstick is `ref_brake`, computed by the run itself with the what-if fork (full braking
from the controller's trigger on the plant's own state, `mil.whatif.reference`), not a stored
number: the run collides only where it does, and then no more than 1 m/s harder.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.types import Mode
from mil.loop import MODE_CODES
from mil.runner import run_scenario
from mil.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent / "scenarios"
STEER = MODE_CODES[Mode.STEER]


@pytest.mark.req("TRF-052", "TRF-051", "TRF-050")
def test_a_car_revealed_during_a_low_estimate_evasion_is_no_worse_than_braking(fmu_path):
    r = run_scenario(
        load_scenario(SCENARIOS / "second-object-1678.toml"), fmu_path=fmu_path, plots=False
    )
    k, d = r.kpis, r.timeseries
    steer = np.flatnonzero(d["mode"] == STEER)
    seen = np.flatnonzero(d["second.detected"] > 0.5)
    assert steer.size and seen.size and d["t"][seen[0]] > d["t"][steer[0]]  # revealed mid-evasion
    ref = k["ref_brake"]
    assert ref["basis"] == "trigger" and ref["at"] == pytest.approx(d["t"][steer[0]])
    # 29.6 m/s, 61.1 m: full braking (~9.5 m/s^2 after ~0.5 s) stops within about 61 m
    assert ref["collision"] is False
    assert k["collision"] is False
