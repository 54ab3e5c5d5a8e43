"""Issue 14: the traffic campaign's runs worse than braking outside the second-object family,
each as its own scenario file in closed loop, judged against `ref_brake` (full braking forked
from the trigger on the plant, `mil.whatif.reference`), plus the braking in flight by hand.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from controller_fakes import lead_at, make, simulate

from common.constants import G
from controller.brake_demand import BrakeDemandLog
from controller.brake_outcome import braking_min_gap
from controller.safety_distance import BrakeTiming
from controller.types import Mode, MotionClass, ObjectClass, Target
from mil.loop import MODE_CODES
from mil.runner import run_scenario
from mil.scenario import load_scenario
from mil.whatif.reference import worse_than_braking

SCENARIOS = Path(__file__).resolve().parent / "scenarios"
STEER = MODE_CODES[Mode.STEER]
FULL_PEDAL = 15.0  # m/s^2, the brake system's full range (the what-if branch's full pedal)


def run(fmu_path: Path, name: str):
    return run_scenario(load_scenario(SCENARIOS / f"{name}.toml"), fmu_path=fmu_path, plots=False)


@pytest.mark.req("TRF-040")
def test_escalating_the_demand_keeps_the_braking_in_flight():
    # 4 m/s^2 commanded at 0.00 and 0.05 s, 10 m/s^2 at 0.10 s; dead time 0.35 s, build-up 0.3 s
    log = BrakeDemandLog(0.75)
    for t, demand in ((0.0, 4.0), (0.05, 4.0), (0.1, 10.0)):
        log.record(t, demand)
    ahead = np.array([0.2, 0.3, 0.5, 0.6, 0.9])
    # at 0.12 s + ahead the level is the mean demand over [.. - 0.65, .. - 0.35], by hand:
    # 0.32 s -> nothing yet; 0.42: 4 x 0.07 / 0.3; 0.62: (4 x 0.1 + 10 x 0.02) / 0.3;
    # 0.72: window [0.07, 0.37]: (4 x 0.03 + 10 x 0.02) / 0.3 (the 10 held only to 0.12);
    # 1.02: window [0.37, 0.67], after every demand -> 0
    expected = [0.0, 4 * 0.07 / 0.3, (4 * 0.1 + 10 * 0.02) / 0.3, (0.12 + 0.2) / 0.3, 0.0]
    assert log.in_flight(0.12, ahead, 0.35, 0.3) == pytest.approx(expected, abs=1e-9)
    # escalating to 10 a moment after 4 was commanded: the 4 already in flight stops the ego
    # sooner than a fresh 10 after a whole dead time; predicted from its stopping distance
    stopped = Target(
        track_id=1,
        x=42.25,
        y=0.0,
        vx=0.0,
        vy=0.0,
        ax=0.0,
        ay=0.0,
        length=4.5,
        width=1.9,
        heading=0.0,
        cls=ObjectClass.CAR,
        motion=MotionClass.STATIONARY,
        gap=40.0,
    )
    timing = BrakeTiming(tau1=0.35, tau2=0.3, t_driver=1.2)
    fresh = braking_min_gap(stopped, 20.0, 0.0, 10.0, timing)
    kept = braking_min_gap(
        stopped, 20.0, 0.0, 10.0, timing, pending=lambda a: log.in_flight(0.12, a, 0.35, 0.3)
    )
    # by hand, a fresh 10 after 0.35 s and a 0.3 s ramp: 20 x 0.5 + 400 / 20 = 30 m travelled
    assert fresh == pytest.approx(40.0 - 30.0, abs=0.3)
    assert kept > fresh + 0.2


@pytest.mark.req("TRF-041", "TRF-007")
def test_braking_at_the_friction_cap_brakes_as_hard_as_full_braking(fmu_path):
    r = run(fmu_path, "stopped-mu05-estimate-high")
    k, d = r.kpis, r.timeseries
    assert not worse_than_braking(k) and k["collision"] is False, k
    braking = np.flatnonzero(d["cmd_brake_decel"] > 0.0)
    assert braking.size and d["t"][braking[0]] == pytest.approx(k["ref_brake"]["at"])
    # the estimate 0.65 g caps a_max (7) at 6.4 m/s^2: braking at the cap is the full demand
    assert d["cmd_brake_decel"][braking[0]] == FULL_PEDAL


@pytest.mark.req("TRF-042", "TRF-007")
def test_an_evasion_that_must_outrun_a_crossing_pedestrian_gives_way_to_full_braking(fmu_path):
    r = run(fmu_path, "pedestrian-walks-into-evasion")
    k, d = r.kpis, r.timeseries
    assert k["ref_brake"]["collision"] is False
    assert k["collision"] is False and not (d["mode"] == STEER).any(), k


@pytest.mark.req("TRF-043", "TRF-007", "TRF-012")
@pytest.mark.parametrize("run_id", [1765, 1831])
def test_the_held_evasion_passes_an_oncoming_car_that_stopped_drifting(fmu_path, run_id):
    r = run(fmu_path, f"oncoming-drift-{run_id}")
    k = r.kpis
    assert k["ref_brake"]["collision"]  # braking cannot avoid an oncoming car
    assert not worse_than_braking(k), k
    assert k["collision"] is False and k["maneuver"] == "steer"


@pytest.mark.req("TRF-044")
def test_an_evasion_out_of_full_braking_keeps_braking_within_the_friction_circle():
    # ego 20 m/s, lead 15 m/s 18 m ahead: braking at 7 avoids (closing 5 m/s: 0.5 s x 5 +
    # 25 / 14 = 4.3 m < 18 m); at 0.3 s, about 16.5 m ahead, the lead brakes at 10 m/s^2 and
    # stops 11.25 m on, 27.8 m away; the ego needs 0.5 s x 20 + 400 / 19.6 = 30.4 m even at the
    # friction limit: only an evasion is left
    lead = lead_at(18.0, 15.0, decel=10.0, t_brake=0.3)
    controller, _, lateral, _ = make()
    run = simulate(controller, [lead], 20.0, 1.5, lateral=lateral)
    seq = run.sequence()
    assert seq[:2] == [Mode.FULL_BRAKE, Mode.STEER], seq
    k = run.first(Mode.STEER)
    plan = lateral.plans[k]
    for i in range(k, len(run.t)):
        if run.diagnostics[i].mode is not Mode.STEER:
            break
        # the friction circle's rest beside the plan's lateral acceleration now, mu 1 (by hand)
        ay = float(np.interp(run.t[i], plan.t, np.abs(plan.ay)))
        assert run.commands[i].brake_decel == pytest.approx(np.sqrt(G**2 - ay**2), rel=1e-9)
