"""Issue 18 (task C): the lateral MPC's braking bands are built with fewer calls; each cheaper
path gives what the general one it replaces gives, bit for bit (the golden master checks whole
runs; these the band grid beyond what the paper runs reach)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from common.constants import G
from controller.lateral_mpc import (
    NX,
    LateralMpcConfig,
    _state_weights,
    _steady_state,
    _steady_states,
    band_count,
    band_model,
    braking_band_model,
    braking_dynamics,
    braking_prediction,
    dlqr,
    error_dynamics,
    zoh,
)
from mil.controller_files import controller_for

PAPER = controller_for("paper")._lateral
CFG: LateralMpcConfig = PAPER.config
VEHICLE = PAPER.vehicle
SPEEDS = (2.0, 7.5, 16.0, 25.0, 33.5, 45.0)  # m/s, across the schedule
DECELS = (0.5, 4.0, 7.0, 10.0)  # m/s^2, across the braking model's bands


def _replaced_dynamics(speed: float, decel: float) -> tuple[np.ndarray, np.ndarray]:
    """The braking model as it was built before: a vehicle copy with the loaded stiffnesses."""
    transfer = decel * CFG.cg_height / G
    stiff = dataclasses.replace(
        VEHICLE,
        cf=VEHICLE.cf * (1.0 + transfer / VEHICLE.lr),
        cr=VEHICLE.cr * (1.0 - transfer / VEHICLE.lf),
    )
    model = error_dynamics(stiff, speed)
    model.A[1, 2] -= decel
    return model.A, model.B


@pytest.mark.req("PRQ-001")
@pytest.mark.parametrize("decel", DECELS)
def test_braking_models_and_steady_states_equal_the_general_construction(decel: float) -> None:
    assert CFG.braking_model and CFG.cg_height > 0.0  # the paper profile uses what is checked
    models = [braking_dynamics(VEHICLE, v, decel, CFG.cg_height) for v in SPEEDS]
    for v, model in zip(SPEEDS, models, strict=True):
        a, b = _replaced_dynamics(v, decel)
        assert np.array_equal(model.A, a) and np.array_equal(model.B, b)
    x_ss, u_ss = _steady_states(models)
    for k, model in enumerate(models):
        x, u = _steady_state(model)
        assert np.array_equal(x_ss[k], x) and u_ss[k] == u
        assert np.signbit(x_ss[k]).tolist() == np.signbit(x).tolist()


@pytest.mark.req("PRQ-001")
@pytest.mark.parametrize("decel_index", [1, 8, 20])
def test_a_braking_bands_fallback_gain_solved_on_first_use_equals_the_eager_one(
    decel_index: int,
) -> None:
    q, r = _state_weights(CFG), np.array([[CFG.r_steer]])
    for index in (0, band_count(CFG) // 2, band_count(CFG) - 1):
        speed = CFG.speed_min + CFG.speed_band * index
        *_, held = braking_prediction(CFG, VEHICLE, speed, CFG.decel_band * decel_index)
        eager, _ = dlqr(held[0, :, :NX], held[0, :, NX : NX + 1], q, r)
        band = braking_band_model.__wrapped__(CFG, VEHICLE, index, decel_index)
        assert "gain" not in band.__dict__  # not solved while building the band
        assert np.array_equal(band.gain, np.asarray(eager)[0])
        assert band.gain is band.gain and not band.gain.flags.writeable


@pytest.mark.req("PRQ-001")
def test_a_constant_speed_bands_gain_is_its_terminal_costs_dlqr_gain() -> None:
    index = round((25.0 - CFG.speed_min) / CFG.speed_band)
    ad, b_d = zoh(error_dynamics(VEHICLE, CFG.speed_min + CFG.speed_band * index), CFG.model_dt)
    gain, _ = dlqr(ad, b_d[:, :1], _state_weights(CFG), np.array([[CFG.r_steer]]))
    band = band_model(CFG, VEHICLE, index)
    assert np.array_equal(band.gain, np.asarray(gain)[0]) and not band.gain.flags.writeable
