"""Issue 14, second part: the evasion's predicted clearance, checked every cycle.

Expected separations are box geometry by hand: the ego (4.85 m x 1.85 m, its centre 0.225 m
behind the centre of gravity) against a 4.5 m x 1.9 m car; the closed-loop reference is
`ref_brake` (full braking on the plant, forked at the trigger).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from controller_fakes import FakeReplanner, second_car_revealed

from controller.plan_check import plan_clearance
from controller.types import Mode, MotionClass, ObjectClass, Plan, Target
from controller.vehicle import VehicleConfig
from mil.runner import run_scenario
from mil.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent / "scenarios"
HALF_Y = 0.5 * 1.85 + 0.5 * 1.9  # ego and car half widths, m
HALF_X = 0.5 * 4.85 + 0.5 * 4.5


def straight(v: float = 20.0) -> Plan:
    t = np.arange(0.0, 2.0 + 1e-9, 0.1)
    z = np.zeros_like(t)
    return Plan(t=t, x=v * t, y=z, vy=z, ay=z, heading=z, curvature=z, side=1,
                corridor_min=z - 1.75, corridor_max=z + 1.75)  # fmt: skip


def car(x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> Target:
    motion = MotionClass.STATIONARY if vx == 0.0 else MotionClass.SAME_DIRECTION
    return Target(track_id=1, x=x, y=y, vx=vx, vy=vy, ax=0.0, ay=0.0, length=4.5, width=1.9,
                  heading=0.0, cls=ObjectClass.CAR, motion=motion, gap=x - 2.2 - 2.25)  # fmt: skip


@pytest.mark.req("TRF-010")
def test_plan_clearance_is_the_box_separation_by_hand():
    vehicle = VehicleConfig()
    # a stopped car beside the path: passed 2.0 m centre to centre
    assert plan_clearance(straight(), [car(30.0, 2.0)], 0.0, vehicle) == pytest.approx(2.0 - HALF_Y)
    # a car alongside closing across at 1 m/s from 3.5 m: 1.5 m apart at the plan's end (2 s)
    alongside = car(-0.225, 3.5, vx=20.0, vy=-1.0)
    got = plan_clearance(straight(), [alongside], 0.0, vehicle)
    assert got == pytest.approx(1.5 - HALF_Y)
    # from t = 1 s on a stopped car at x = 5 m is behind: 19.775 - 5 m centre to centre
    assert plan_clearance(straight(), [car(5.0, 0.0)], 1.0, vehicle) == pytest.approx(
        19.775 - 5.0 - HALF_X
    )
    assert plan_clearance(straight(), [], 0.0, vehicle) == np.inf


@pytest.mark.req("TRF-011", "TRF-004")
def test_evasion_is_given_up_when_its_replanned_path_would_hit_a_revealed_car():
    # the planner fake always continues its plan (a replan never fails): only the clearance
    # check can end the evasion; a stopped car in the target lane is reported from 0.5 s on
    run = second_car_revealed(FakeReplanner())
    seq = run.sequence()
    assert seq[0] is Mode.STEER and seq[1] in (Mode.PRECRASH, Mode.FULL_BRAKE), seq
    k = run.first(seq[1])
    assert "predicted clearance" in run.diagnostics[k].reason
    # the track is confirmed after 3 updates (0.02 s), then given up at the next replan (0.1 s)
    assert 0.5 < run.t[k] <= 0.5 + 0.03 + 0.1 + 1e-9


@pytest.mark.req("TRF-012")
def test_oncoming_car_that_stops_drifting_is_hit_no_harder_than_braking(fmu_path):
    k = run_scenario(
        load_scenario(SCENARIOS / "oncoming-drift-stops.toml"), fmu_path=fmu_path, plots=False
    ).kpis
    ref = k["ref_brake"]
    assert ref is not None and ref["collision"]  # braking cannot avoid an oncoming car
    assert (k["impact_speed"] if k["collision"] else 0.0) <= ref["impact_speed"] + 1.0
