"""The `limit` profile's moment to act (issue 15, acceptance 4): full braking predicted as the
plant brakes, the preference between the last points to brake and to steer, and the what-if
branches that judge it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from controller_fakes import stopped_car
from scipy.integrate import solve_ivp

from common.constants import G
from controller.brake_outcome import braking_min_gap
from controller.decision import DecisionConfig, RiskLevel, assess_risk, full_braking
from controller.last_point import last_point, with_last_point
from controller.types import EgoState, MotionClass, Target
from mil.controller_files import load_profile

LIMIT = load_profile("limit")
FAR = 500.0  # m, a stopped car far enough to stop short of from any cell's speed


def _predicted_stop(v: float, mu: float, cfg: DecisionConfig, resistance) -> float:
    """The stopping distance the controller predicts for full braking from v (m)."""
    decel, timing = full_braking(mu, cfg)
    return FAR - braking_min_gap(
        stopped_car(FAR), v, 0.0, decel, timing, None, resistance=resistance
    )


@pytest.mark.req("LIM-020")
def test_full_braking_ramps_at_the_full_demand_to_the_abs_share() -> None:
    cfg = DecisionConfig(full_brake_share=0.95)
    decel, timing = full_braking(0.5, cfg)
    assert decel == pytest.approx(0.95 * 0.5 * G)
    # the brake ramps the demand (15 m/s^2) over tau2, so it reaches 4.66 m/s^2 in 0.093 s
    assert timing.tau2 == pytest.approx(0.3 * decel / 15.0)
    assert timing.tau1 == cfg.tau1
    assert full_braking(0.5, DecisionConfig()) == (0.5 * G, DecisionConfig().timing)


@pytest.mark.req("LIM-020")
def test_drag_and_rolling_resistance_shorten_the_stop_as_an_ode_solver_says() -> None:
    cfg = DecisionConfig(full_brake_share=0.95)
    c, r = 2.4e-4, 0.1  # 1/m and m/s^2, about the sedan's
    v0, mu = 35.0, 0.3
    decel, timing = full_braking(mu, cfg)

    def brake(t: float) -> float:
        return decel * min(max((t - timing.tau1) / timing.tau2, 0.0), 1.0)

    def rhs(t: float, s: np.ndarray) -> list[float]:
        v = max(s[1], 0.0)
        return [v, -(brake(t) + c * v * v + r) if v > 0.0 else 0.0]

    stop = solve_ivp(
        rhs, (0.0, 40.0), [0.0, v0], max_step=0.005, rtol=1e-9, atol=1e-9,
        events=lambda t, s: s[1], dense_output=True,
    )  # fmt: skip
    expected = float(stop.y_events[0][0][0])
    plain = _predicted_stop(v0, mu, cfg, None)
    resisted = _predicted_stop(v0, mu, cfg, (c, r))
    # the prediction's explicit 20 ms steps: within 0.5 % of the solver's 200 m
    assert resisted == pytest.approx(expected, rel=5e-3)
    assert plain - resisted > 0.04 * plain  # drag is ~10 % of 2.8 m/s^2 at 35 m/s


@pytest.mark.req("LIM-021")
def test_the_limit_profile_predicts_the_plants_full_braking_stop(fmu_path) -> None:
    from models.plant import Plant, PlantInputs

    cfg = LIMIT.decision
    resistance = LIMIT.vehicle.resistance_decel
    for mu in (1.0, 0.5, 0.3):
        for v in (10.0, 20.0, 35.0):
            with Plant(fmu_path, v0=v) as plant:
                x0, out = plant.outputs.x, plant.outputs
                while out.vx > 0.01:
                    out = plant.step(PlantInputs(brake_decel=cfg.full_demand, mu=(mu,) * 4), 0.01)
                actual = out.x - x0
            error = _predicted_stop(v, mu, cfg, resistance) - actual
            # never short (it would act late), and at most 0.05 s of travel long (early)
            assert -0.1 <= error <= 0.05 * v, (mu, v, error, actual)


def _ego(v: float) -> EgoState:
    return EgoState(0.0, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class _Planner:
    def __init__(self, feasible: bool) -> None:
        self.feasible = feasible
        self.asked: list[float] = []

    def __call__(self, ego: EgoState, dt: float) -> bool:
        self.asked.append(dt)
        return self.feasible


def _just_inside_the_last_point_to_brake(v: float, cfg: DecisionConfig) -> Target:
    """A stopped car 0.3 m inside the gap full braking needs from one look-ahead later."""
    stop = _predicted_stop(v, 1.0, cfg, None)
    return stopped_car(stop + v * cfg.last_point_lookahead + cfg.brake_margin - 0.3)


@pytest.mark.req("LIM-022")
def test_above_the_brake_first_speed_braking_waits_for_a_later_last_point_to_steer() -> None:
    cfg = DecisionConfig(
        last_point_lookahead=0.1, a_max=10.0, full_brake_share=0.95, brake_preference=0.2,
        brake_first_speed=17.0,
    )  # fmt: skip
    lateral = (0.0, 0.925 + cfg.corridor_margin)
    for v, feasible, acts, asked in (
        (25.0, True, False, [0.2]),  # steering can wait 0.2 s more: not yet
        (25.0, False, True, [0.2]),  # it cannot: the last point of the best action, braking
        (15.0, True, True, []),  # R152's range: braking wherever it avoids
    ):
        target = _just_inside_the_last_point_to_brake(v, cfg)
        risk = assess_risk([target], v, 1.0, cfg, 0.0, lateral)
        assert risk.limit_gap >= cfg.brake_margin and risk.brake_gap == risk.limit_gap
        planner = _Planner(feasible)
        point = last_point([target], _ego(v), v, 1.0, cfg, 0.0, lateral, risk.limit_gap, planner)
        assert planner.asked == asked and point.act_now is acts, (v, feasible)
        level = with_last_point(risk, [target], v, cfg, 0.0, point).level
        assert (level is RiskLevel.CRITICAL) is acts and level >= RiskLevel.WARNING
    # a car braking ahead (its stop is not foreseen at its present velocity): braking, unasked
    v, lead = 25.0, replace(_just_inside_the_last_point_to_brake(25.0, cfg), vx=0.05, ax=-7.0)
    lead = replace(lead, motion=MotionClass.EMERGENCY_BRAKING)
    risk = assess_risk([lead], v, 1.0, cfg, 0.0, lateral)
    assert risk.limit_gap >= cfg.brake_margin  # it stops within the gap: it keeps the margin
    planner = _Planner(True)
    point = last_point([lead], _ego(v), v, 1.0, cfg, 0.0, lateral, risk.limit_gap, planner)
    assert planner.asked == [] and point.act_now


@pytest.mark.req("LIM-022")
def test_the_trigger_keys_are_off_in_paper_and_r152_and_set_in_limit() -> None:
    for name in ("paper", "r152"):
        d = load_profile(name).decision
        assert (d.full_brake_share, d.brake_preference, d.brake_first_speed) == (0.0, 0.0, 0.0)
    d = LIMIT.decision
    assert 0.9 <= d.full_brake_share <= 1.0
    assert d.brake_preference == pytest.approx(0.2)  # acceptance 4's 0.2 s
    assert d.brake_first_speed >= 60.0 / 3.6  # UN R152 reaches 60 km/h
    with pytest.raises(ValueError, match="full_brake_share"):
        DecisionConfig(full_brake_share=1.2)


@pytest.mark.req("LIM-023")
def test_a_heading_hold_at_walking_pace_stays_in_the_plants_steering_range() -> None:
    from controller.types import ControllerInput, DriverInput, RoadInfo
    from mil.whatif.laws import WHEEL_RANGE, SteerLaw

    law = SteerLaw("brake_steer_left", 0.0, 0.0, 2.0, 0.4, 16.0, 2.84)
    # yawed 0.6 rad at 1 m/s: the hold asks 16 * 2.84 * 0.6 / (2 * 0.5) = 27 rad, past the stop
    ego = EgoState(2.0, 0.0, 0.0, 0.6, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    inp = ControllerInput(ego, (), RoadInfo(3.5, 1, 0, 1.0), DriverInput())
    cmd, _ = law.step(inp)
    assert cmd.steering_wheel_angle == -WHEEL_RANGE == -20.0
    assert math.isclose(WHEEL_RANGE, 20.0)  # fmu_src/variables.csv: steering_wheel_angle_cmd
