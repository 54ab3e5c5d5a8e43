"""Issue 14, run 545 and the tracker's stopped cars: a lead's hard braking hidden by sensor
latency, and a braked road user that comes to rest (it does not reverse)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from common.constants import G
from controller.decision import (
    DecisionConfig,
    DecisionStateMachine,
    RiskAssessment,
    RiskLevel,
    assess_risk,
)
from controller.types import DriverInput, Mode, MotionClass, ObjectClass, PlanResult, Target
from mil.loop import MODE_CODES
from mil.runner import run_scenario
from mil.scenario import load_scenario
from mil.whatif.reference import worse_than_braking
from mil_tests.test_tracking import braking_lead, run

SCENARIOS = Path(__file__).resolve().parent / "scenarios"
CFG = DecisionConfig()


def lead(gap: float, vx: float) -> Target:
    """A car in the ego lane `gap` ahead at `vx`, not seen braking (ax 0 +- 0.4 m/s^2)."""
    return Target(
        track_id=1, x=gap + 2.25, y=0.0, vx=vx, vy=0.0, ax=0.0, ay=0.0, length=4.5, width=1.9,
        heading=0.0, cls=ObjectClass.CAR, motion=MotionClass.SAME_DIRECTION, gap=gap,
        ax_sigma=0.4,
    )  # fmt: skip


def rest_position(x: float, vx: float, ax: float) -> float:
    """Where an object at `x`, `vx`, `ax` is 1 s on at constant acceleration, stopping at zero
    speed when the acceleration opposes the speed (the consumers' own prediction)."""
    tc = min(-vx / ax, 1.0) if vx * ax < 0.0 else 1.0
    return x + vx * tc + 0.5 * ax * tc * tc


@pytest.mark.req("TRF-070")
@pytest.mark.parametrize("latency, dropout", [(0.0, 0.0), (0.1, 0.2)])
def test_a_braked_car_stops_where_kinematics_puts_it_and_stays(latency, dropout):
    # 16.7 m/s braking at 7 m/s^2 from t = 0.5 s: 30 + 16.7 x 0.5 + 16.7^2 / 14 = 58.27 m at
    # t = 0.5 + 16.7 / 7 = 2.886 s
    t_stop, x_stop = 0.5 + 16.7 / 7.0, 30.0 + 16.7 * 0.5 + 16.7**2 / 14.0
    seen = 0
    for t, est in run([braking_lead(0.5)], 4.0, sp=0.0, sv=0.0, latency=latency, dropout=dropout):
        if t < t_stop or not est:
            continue
        (tr,) = est
        seen += 1
        assert tr.x == pytest.approx(x_stop, abs=0.02)
        assert tr.vx >= -0.1  # no reversing
        assert not (tr.ax < 0.0 and tr.vx <= 0.0)  # no deceleration left at rest
        # no prediction moves it back by more than the filter's settling after the stop (a
        # speed of a few cm/s either way, its acceleration estimate ringing up to ~0.4 m/s^2)
        assert x_stop - 0.1 <= rest_position(tr.x, tr.vx, tr.ax) <= x_stop + 0.3
    assert seen > 50


@pytest.mark.req("TRF-071")
def test_a_max_keeps_its_reserve_against_a_lead_braking_at_the_friction_limit():
    # Ego 19.17 m/s, a_max 7 after tau1 0.35 s and a linear build-up over tau2 0.3 s:
    # 19.17 x 0.35 + (19.17 x 0.3 - 7 x 0.3^2 / 6) + (19.17 - 7 x 0.15)^2 / 14 = 35.81 m;
    # the lead at 17.33 m/s braking at 1.0 x 9.81 m/s^2 stops in 17.33^2 / 19.62 = 15.31 m.
    ego_travel = 19.17 * 0.35 + (19.17 * 0.3 - 7.0 * 0.09 / 6.0) + (19.17 - 1.05) ** 2 / 14.0
    lead_travel = 17.33**2 / (2.0 * G)
    for gap in (15.6, 40.0):
        risk = assess_risk([lead(gap, 17.33)], 19.17, 1.0, CFG)
        # as estimated (no braking) a_max avoids; the ego is faster all along, so the least
        # gap is where it stops
        assert risk.brake_gap > 10.0
        assert risk.reserve_gap == pytest.approx(gap + lead_travel - ego_travel, abs=0.3)
        assert risk.a_max_holds() is (gap == 40.0)
    off = assess_risk([lead(15.6, 17.33)], 19.17, 1.0, DecisionConfig(lead_brake_share=0.0))
    assert off.reserve_gap == math.inf and off.a_max_holds()
    stopped = replace(lead(15.6, 0.0), motion=MotionClass.STATIONARY)
    assert assess_risk([stopped], 19.17, 1.0, CFG).reserve_gap == math.inf  # it cannot brake


@pytest.mark.req("TRF-071")
@pytest.mark.parametrize("reserve, mode", [(-0.1, Mode.FULL_BRAKE), (0.1, Mode.BRAKE)])
def test_braking_at_a_min_escalates_when_a_max_loses_its_reserve(reserve, mode):
    machine = DecisionStateMachine(CFG)
    brake = assess_risk([lead(18.0, 17.0)], 20.0, 1.0, CFG)  # L_s 15.8 < 18 <= L_b 21.7 m
    assert brake.level is RiskLevel.BRAKE
    machine.step(0.0, brake, DriverInput(), 20.0, False, lambda: PlanResult(False, "none"))
    assert machine.mode is Mode.BRAKE
    risk = RiskAssessment(
        worst=brake.worst, release_level=brake.release_level, a_min=4.0, a_max=7.0,
        brake_gap=5.0, limit_gap=8.0, reserve_gap=reserve,
    )  # fmt: skip
    machine.step(0.01, risk, DriverInput(), 20.0, False, lambda: PlanResult(False, "none"))
    assert machine.mode is mode


@pytest.mark.req("TRF-072", "TRF-071")
def test_run_545_lead_braking_under_latency_is_no_worse_than_full_braking(fmu_path):
    r = run_scenario(
        load_scenario(SCENARIOS / "lead-braking-545.toml"), fmu_path=fmu_path, plots=False
    )
    k, d = r.kpis, r.timeseries
    ref = k["ref_brake"]  # full braking forked from the first braking cycle (mil.whatif)
    assert ref["collision"] is False and ref["basis"] == "trigger"
    assert k["collision"] is False and not worse_than_braking(k)
    # the full demand within two cycles of the first braking cycle, not at L_s
    first = int(np.flatnonzero(d["cmd_brake_decel"] > 0.0)[0])
    full = np.flatnonzero(d["cmd_brake_decel"] >= CFG.full_demand)
    assert full.size and d["t"][full[0]] - d["t"][first] <= 0.02 + 1e-9
    assert d["mode"][full[0]] == MODE_CODES[Mode.FULL_BRAKE]
