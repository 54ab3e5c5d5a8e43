"""The lateral MPC's braking model (issue 14, TRF-030) against an independent integration.

The expected motion is the single-track model written here from its forces, in the body frame
(tire forces from the slip angles, axle loads shifted by the longitudinal load transfer
m a h / L), with the path errors' kinematics e1' = v_y + v e2 and e2' = r - v kappa, integrated
by scipy's solve_ivp at a speed falling at a constant deceleration: not the MPC's matrices.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from common.constants import G
from controller.lateral_mpc import (
    LateralMpcConfig,
    band_model,
    braking_band_model,
    braking_prediction,
)
from controller.vehicle import VehicleConfig

VEHICLE = VehicleConfig()
CG_HEIGHT = 0.55  # m
CFG = LateralMpcConfig(braking_model=True, cg_height=CG_HEIGHT)
V0, DECEL = 25.0, 7.0  # m/s, m/s^2: 0.8 s of horizon sheds 5.6 m/s


def _inputs() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x0, a road-wheel command per step (a steering swing), the path yaw rate per step."""
    n = CFG.horizon
    k = np.arange(n)
    x0 = np.array([0.05, 0.1, 0.01, 0.02, 0.01])
    u = 0.03 * np.sin(2.0 * np.pi * k / n)
    d = 0.1 * np.cos(np.pi * k / n)
    return x0, u, d


def _integrated(x0: np.ndarray, u: np.ndarray, d: np.ndarray, decel: float, h: float) -> np.ndarray:
    """States at the end of each step, the body-frame single-track model decelerating at
    `decel` with the axle loads under the transfer m decel h / L (inputs held over each step)."""
    veh, dt = VEHICLE, CFG.model_dt
    m, iz, lf, lr, L = veh.mass, veh.iz, veh.lf, veh.lr, veh.wheelbase
    load_f = (G * lr + decel * h) / (G * lr)  # front axle load over its static load
    load_r = (G * lf - decel * h) / (G * lf)
    cf, cr = veh.cf * load_f, veh.cr * load_r

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        k = min(int(t / dt), len(u) - 1)
        e1, e1d, e2, e2d, delta = x
        v = V0 - decel * t
        vy, r = e1d - v * e2, e2d + d[k]  # body lateral speed and yaw rate
        fyf = cf * (delta - (vy + lf * r) / v)
        fyr = cr * (-(vy - lr * r) / v)
        vy_dot = (fyf + fyr) / m - v * r
        r_dot = (lf * fyf - lr * fyr) / iz
        # e1'' = d/dt (vy + v e2) = vy' + v' e2 + v e2'; e2'' = r' (kappa v held per step)
        return np.array(
            [e1d, vy_dot - decel * e2 + v * e2d, e2d, r_dot, (u[k] - delta) / veh.steering_lag]
        )

    assert L > 0.0
    t_end = dt * np.arange(1, len(u) + 1)
    sol = solve_ivp(
        rhs, (0.0, t_end[-1]), x0, t_eval=t_end, rtol=1e-10, atol=1e-12, max_step=dt / 4
    )
    return sol.y.T


def _predicted(phi: np.ndarray, gamma: np.ndarray, psi: np.ndarray, x0, u, d) -> np.ndarray:
    return (
        np.einsum("kij,j->ki", phi, x0)
        + np.einsum("kij,j->ki", gamma, u)
        + np.einsum("kij,j->ki", psi, d)
    )


@pytest.mark.req("TRF-030")
def test_braking_prediction_follows_the_integrated_single_track_model():
    x0, u, d = _inputs()
    truth = _integrated(x0, u, d, DECEL, CG_HEIGHT)
    _, phi, gamma, psi, _ = braking_prediction(CFG, VEHICLE, V0, DECEL)
    error = np.abs(_predicted(phi, gamma, psi, x0, u, d) - truth)
    scale = np.abs(truth).max(axis=0)
    # each step's model is at its middle's speed: the speed's change within a 0.02 s step
    # (0.14 m/s of 25) is the only approximation: second order in the step, within 0.1 % of
    # each state's range
    assert np.all(error.max(axis=0) <= 1e-3 * scale), (error.max(axis=0), scale)


@pytest.mark.req("TRF-030")
def test_constant_speed_model_mispredicts_a_braking_car():
    """The motion the braking model predicts is not the constant-speed one: the constant-speed
    band model at the start speed misses the integrated lateral error 100x more."""
    x0, u, d = _inputs()
    truth = _integrated(x0, u, d, DECEL, CG_HEIGHT)
    _, phi, gamma, psi, _ = braking_prediction(CFG, VEHICLE, V0, DECEL)
    braking_err = np.abs(_predicted(phi, gamma, psi, x0, u, d) - truth)[:, 0].max()
    _, phi0, gamma0, psi0, _ = braking_prediction(CFG, VEHICLE, V0, 0.0)  # = the band model
    constant_err = np.abs(_predicted(phi0, gamma0, psi0, x0, u, d) - truth)[:, 0].max()
    assert constant_err > 100.0 * braking_err


@pytest.mark.req("TRF-030")
def test_braking_prediction_at_zero_deceleration_is_the_band_models():
    """At zero deceleration the LTV prediction is the constant-speed band model's (same QP)."""
    index = round((V0 - CFG.speed_min) / CFG.speed_band)
    band = band_model(CFG, VEHICLE, index)
    braking = braking_band_model(CFG, VEHICLE, index, 0)
    np.testing.assert_allclose(braking.hessian, band.hessian, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(braking.gd, band.gd, rtol=1e-9, atol=1e-6)
