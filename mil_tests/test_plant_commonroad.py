"""Plant against an independent model: the multi-body model of commonroad-vehicle-models
(Althoff and Wuersching, "CommonRoad: Vehicle Models", 2020), parameter set 2.

Mapping of that model onto ours: its mass, unsprung masses (per axle there, per wheel here),
inertias, axle distances, tracks, CG height, springs, dampers, auxiliary roll stiffness
(K_ts, negative there, an anti-roll bar here), roll-axis heights, wheel radius and inertia,
tire vertical stiffness and the Magic Formula's pure-slip coefficients (B = K/(C D) from its
slip stiffnesses p_kx1, p_ky1) become our parameters. It has no drag, rolling resistance,
relaxation length, tire load sensitivity, brake delay, ABS or steering lag: those are off.
Its inputs map to ours as: steering-angle velocity -> our road-wheel angle command (ratio 1,
lag 0, its rate limit), acceleration -> brake demand (torque m*R*a split T_sb front/rear,
i.e. no inertia compensation), no friction input -> mu = 1.
It switches to a kinematic model below 0.1 m/s and cannot stop, so braking is compared by the
distance to reach 1 m/s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("vehiclemodels")
from scipy.integrate import solve_ivp  # noqa: E402
from vehiclemodels.init_mb import init_mb  # noqa: E402
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2  # noqa: E402
from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb  # noqa: E402

from models.plant import Plant, PlantInputs  # noqa: E402

V0 = 25.0
STEER_AMPLITUDE = 0.02  # rad road-wheel
STEER_FREQUENCY = 0.5  # Hz


def commonroad_parameters(p) -> dict[str, float]:
    t = p.tire
    rest = p.l - p.a - p.b
    return {
        "mass": p.m,
        "unsprung_mass_front": p.m_uf / 2,
        "unsprung_mass_rear": p.m_ur / 2,
        "iz": p.I_z,
        "ixx": p.I_Phi_s,
        "iyy": p.I_y_s,
        "lf": p.a,
        "lr": p.b,
        "track_front": p.T_f,
        "track_rear": p.T_r,
        "cg_height": p.h_cg,
        "length": p.l,
        "width": p.w,
        "cg_to_front": p.a + rest / 2,
        "cg_to_rear": p.b + rest / 2,
        "spring_front": p.K_sf,
        "spring_rear": p.K_sr,
        "damper_front": p.K_sdf,
        "damper_rear": p.K_sdr,
        "arb_front": -p.K_tsf,
        "arb_rear": -p.K_tsr,
        "roll_centre_height_front": p.h_raf,
        "roll_centre_height_rear": p.h_rar,
        "pitch_centre_height": 0.0,
        "wheel_radius": p.R_w,
        "wheel_inertia": p.I_y_w,
        "tire_vertical_stiffness": p.K_zt,
        "tire_vertical_damping": 0.0,
        "tire_long_b": t.p_kx1 / (t.p_cx1 * t.p_dx1),
        "tire_long_c": t.p_cx1,
        "tire_long_d": t.p_dx1,
        "tire_long_e": t.p_ex1,
        "tire_lat_b_front": abs(t.p_ky1) / (t.p_cy1 * t.p_dy1),
        "tire_lat_b_rear": abs(t.p_ky1) / (t.p_cy1 * t.p_dy1),
        "tire_lat_c": t.p_cy1,
        "tire_lat_d": t.p_dy1,
        "tire_lat_e": t.p_ey1,
        "tire_load_sensitivity": 0.0,
        "tire_relaxation_length": 0.0,
        "rolling_resistance": 0.0,
        "drag_coefficient": 0.0,
        "gravity": 9.81,
        "steering_ratio": 1.0,
        "steer_time_constant": 0.0,
        "steer_rate_max": p.steering.v_max,
        "steer_angle_max": p.steering.max,
        "brake_tau1": 0.0,
        "brake_tau2": 0.0,
        "brake_front_share": p.T_sb,
        "brake_inertia_compensation": 0.0,
        "brake_torque_max_front": 1e5,
        "brake_torque_max_rear": 1e5,
        "abs_enabled": 0.0,
        "drive_front_share": p.T_se,
    }


@pytest.fixture(scope="module")
def reference():
    return parameters_vehicle2()


@pytest.fixture(scope="module")
def plant(fmu_path, reference):
    p = Plant(fmu_path, vehicle="sedan", parameters=commonroad_parameters(reference), v0=V0)
    yield p
    p.close()


def _steer_rate(t: float) -> float:
    w = 2 * math.pi * STEER_FREQUENCY
    return STEER_AMPLITUDE * w * math.cos(w * t) if t < 1 / STEER_FREQUENCY else 0.0


def _steer(t: float) -> float:
    w = 2 * math.pi * STEER_FREQUENCY
    return STEER_AMPLITUDE * math.sin(w * t) if t < 1 / STEER_FREQUENCY else 0.0


def _mb(p, inputs, t_end, events=None):
    x0 = init_mb([0.0, 0.0, 0.0, V0, 0.0, 0.0, 0.0], p)
    return solve_ivp(
        lambda t, x: vehicle_dynamics_mb(list(x), inputs(t), p),
        (0.0, t_end),
        x0,
        method="LSODA",
        rtol=1e-7,
        atol=1e-9,
        max_step=0.005,
        events=events,
        dense_output=True,
    )


@pytest.mark.req("PLT-010")
def test_braking_distance_matches_the_multibody_model(plant, reference):
    def slow(t, x):
        return x[3] - 1.0

    slow.terminal = True
    ref = _mb(reference, lambda t: [0.0, -7.0], 10.0, events=slow)
    ref_distance = ref.y_events[0][0][0]
    plant.reset(v0=V0)
    x_start = plant.outputs.x
    while plant.outputs.vx > 1.0:
        plant.step(PlantInputs(brake_decel=7.0), 0.001)
    ours = plant.outputs.x - x_start
    assert 40.0 < ref_distance < 60.0
    assert abs(ours - ref_distance) / ref_distance < 0.05


@pytest.mark.req("PLT-011")
def test_sine_steer_matches_the_multibody_model(plant, reference):
    period = 1 / STEER_FREQUENCY
    ref = _mb(reference, lambda t: [_steer_rate(t), 0.0], period)
    times = np.arange(0.0, period, 0.002)
    states = ref.sol(times).T
    ref_r = np.abs(states[:, 5]).max()
    ref_ay = max(
        abs(vehicle_dynamics_mb(list(x), [_steer_rate(t), 0.0], reference)[10] + x[5] * x[3])
        for t, x in zip(times, states, strict=True)
    )
    plant.reset(v0=V0)
    peak_r = peak_ay = 0.0
    h = 0.001
    for k in range(int(round(period / h))):
        o = plant.step(PlantInputs(steering_wheel_angle=_steer((k + 0.5) * h)), h)
        peak_r, peak_ay = max(peak_r, abs(o.yaw_rate)), max(peak_ay, abs(o.ay))
    assert ref_r > 0.05 and ref_ay > 1.0
    assert abs(peak_r - ref_r) / ref_r < 0.10
    assert abs(peak_ay - ref_ay) / ref_ay < 0.10
