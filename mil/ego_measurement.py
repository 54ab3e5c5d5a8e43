"""What the controller measures of its own vehicle and road (issue 14): the ego state through a
measurement model of the signals a production ECU has, and a friction estimate that can be wrong.

Wheel speeds give the longitudinal speed with a scale error (tyre radius) and noise; the IMU
gives the accelerations and the yaw rate with a bias and noise. Position, heading, lateral
speed and the steering angles come from localisation and the steering sensor, taken as exact.
The noise of step k is drawn from a generator seeded with (seed, k): it holds no state, so a
run and any fork of it see the same samples. All zero (the default): ideal ego sensors.
`road.friction_estimate` scales the true friction the controller is told.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.types import EgoState
from models.road import RoadSpec


@dataclass(frozen=True)
class EgoSensorSpec:
    """The scenario's `[ego_sensors]` table: 1-sigma noise and constant bias of each signal."""

    wheel_speed_noise: float = 0.0  # m/s
    wheel_speed_scale: float = 0.0  # relative scale error of the wheel speeds (0.01: +1 %)
    accel_noise: float = 0.0  # m/s^2
    accel_bias: float = 0.0  # m/s^2, on both axes
    yaw_rate_noise: float = 0.0  # rad/s
    yaw_rate_bias: float = 0.0  # rad/s
    seed: int = 1

    @property
    def ideal(self) -> bool:
        return not any(
            (
                self.wheel_speed_noise,
                self.wheel_speed_scale,
                self.accel_noise,
                self.accel_bias,
                self.yaw_rate_noise,
                self.yaw_rate_bias,
            )
        )


IDEAL = EgoSensorSpec()


def ego_state(out: Any, t: float, spec: EgoSensorSpec = IDEAL, k: int = 0) -> EgoState:
    """`out` is a `models.plant.PlantOutputs` (or anything with its fields); `t` the loop's time,
    passed in so that the controller sees the exact communication-grid time; `k` the loop step
    that keys the noise."""
    vx, ax, ay, yaw_rate = out.vx, out.ax, out.ay, out.yaw_rate
    if not spec.ideal:
        n = np.random.default_rng([spec.seed, k]).standard_normal(4)
        vx = vx * (1.0 + spec.wheel_speed_scale) + spec.wheel_speed_noise * float(n[0])
        ax = ax + spec.accel_bias + spec.accel_noise * float(n[1])
        ay = ay + spec.accel_bias + spec.accel_noise * float(n[2])
        yaw_rate = yaw_rate + spec.yaw_rate_bias + spec.yaw_rate_noise * float(n[3])
    return EgoState(
        t=t,
        x=out.x,
        y=out.y,
        yaw=out.yaw,
        vx=vx,
        vy=out.vy,
        yaw_rate=yaw_rate,
        ax=ax,
        ay=ay,
        road_wheel_angle=out.road_wheel_angle,
        steering_wheel_angle=out.steering_wheel_angle,
    )


def friction_estimate(road: RoadSpec, x: float) -> float:
    """The friction the controller is told at road position `x`: the true one times the
    scenario's estimate factor."""
    return road.mu_at(x) * road.friction_estimate
