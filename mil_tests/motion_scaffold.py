"""Test scaffolding for the motion controllers' unit tests: tiny stand-in vehicles, NOT the plant.

The plant is the FMU; these two models exist only so the controllers can be exercised fast and
with known, deliberately mismatched parameters: a nonlinear single-track model (saturating
tires, steering lag and rate limit) and a point mass with a brake dead time and build-up.
Both integrate at 1 ms with explicit Euler and hold their inputs over a step.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from controller.types import EgoState
from controller.vehicle import VehicleConfig

G = 9.81


@dataclass
class SingleTrack:
    """Nonlinear single-track vehicle at constant forward speed (lateral and yaw motion)."""

    mass: float = 1600.0
    iz: float = 2800.0
    lf: float = 1.25
    lr: float = 1.60
    cf: float = 1.0e5
    cr: float = 1.2e5
    mu: float = 1.0
    steering_lag: float = 0.05
    steering_rate_limit: float = 0.5
    steering_ratio: float = 16.0
    vx: float = 25.0
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    delta: float = 0.0
    ay: float = 0.0
    t: float = 0.0
    ax_cmd: float = 0.0  # imposed forward acceleration (speed profile), m/s^2

    @classmethod
    def like(cls, vehicle: VehicleConfig, **overrides: float) -> SingleTrack:
        """The stand-in with `vehicle`'s mass, geometry, tyre stiffnesses and steering."""
        fields = dict(
            mass=vehicle.mass,
            iz=vehicle.iz,
            lf=vehicle.lf,
            lr=vehicle.lr,
            cf=vehicle.cf,
            cr=vehicle.cr,
            steering_lag=vehicle.steering_lag,
            steering_rate_limit=vehicle.steering_rate_limit,
            steering_ratio=vehicle.steering_ratio,
        )
        return cls(**(fields | overrides))

    def step(self, steering_wheel_angle: float, h: float) -> None:
        dt = 1e-3
        cmd = steering_wheel_angle / self.steering_ratio
        length = self.lf + self.lr
        fzf = self.mass * G * self.lr / length
        fzr = self.mass * G * self.lf / length
        for _ in range(round(h / dt)):
            rate = (cmd - self.delta) / self.steering_lag
            rate = min(max(rate, -self.steering_rate_limit), self.steering_rate_limit)
            self.delta += rate * dt
            alpha_f = self.delta - (self.vy + self.lf * self.yaw_rate) / self.vx
            alpha_r = -(self.vy - self.lr * self.yaw_rate) / self.vx
            fyf = self.mu * fzf * math.tanh(self.cf * alpha_f / (self.mu * fzf))
            fyr = self.mu * fzr * math.tanh(self.cr * alpha_r / (self.mu * fzr))
            vy_dot = (fyf * math.cos(self.delta) + fyr) / self.mass - self.vx * self.yaw_rate
            r_dot = (self.lf * fyf * math.cos(self.delta) - self.lr * fyr) / self.iz
            self.ay = vy_dot + self.vx * self.yaw_rate
            self.x += (self.vx * math.cos(self.yaw) - self.vy * math.sin(self.yaw)) * dt
            self.y += (self.vx * math.sin(self.yaw) + self.vy * math.cos(self.yaw)) * dt
            self.vy += vy_dot * dt
            self.yaw += self.yaw_rate * dt
            self.yaw_rate += r_dot * dt
            self.vx = max(self.vx + self.ax_cmd * dt, 1.0)
            self.t += dt

    def ego(self) -> EgoState:
        return EgoState(
            t=self.t,
            x=self.x,
            y=self.y,
            yaw=self.yaw,
            vx=self.vx,
            vy=self.vy,
            yaw_rate=self.yaw_rate,
            ax=self.ax_cmd,
            ay=self.ay,
            road_wheel_angle=self.delta,
            steering_wheel_angle=self.delta * self.steering_ratio,
        )


class PointMass:
    """Straight-line vehicle: drive torque, a brake with dead time and linear build-up, drag."""

    def __init__(
        self,
        speed: float,
        mass: float = 1600.0,
        rotating_mass: float = 45.0,
        wheel_radius: float = 0.31,
        brake_gain: float = 0.97,
        dead_time: float = 0.35,
        build_up: float = 0.3,
        drag_area: float = 0.7,
        rolling_resistance: float = 0.013,
    ) -> None:
        self.dt = 1e-3
        self.v = speed
        self.t = 0.0
        self.ax = 0.0
        self.mass = mass
        self.m_eff = mass + rotating_mass
        self.r = wheel_radius
        self.brake_gain = brake_gain
        self.c2 = 0.5 * 1.2 * drag_area
        self.f0 = rolling_resistance * mass * G
        self._delay: deque[float] = deque([0.0] * round(dead_time / self.dt))
        self._ramp: deque[float] = deque([0.0] * round(build_up / self.dt))
        self._ramp_sum = 0.0

    def step(self, brake: float, torque: float, h: float) -> None:
        for _ in range(round(h / self.dt)):
            self._delay.append(brake)
            delayed = self._delay.popleft()
            self._ramp.append(delayed)
            self._ramp_sum += delayed - self._ramp.popleft()
            realised = self._ramp_sum / len(self._ramp)
            if self.v > 0.0:
                resistance = self.c2 * self.v**2 + self.f0
                force = torque / self.r - self.brake_gain * realised * self.mass - resistance
                self.ax = force / self.m_eff
                self.v = max(self.v + self.ax * self.dt, 0.0)
            else:
                self.ax = max(torque / self.r - self.f0, 0.0) / self.m_eff if realised == 0 else 0.0
                self.v += self.ax * self.dt
            self.t += self.dt

    def ego(self) -> EgoState:
        return EgoState(
            t=self.t,
            x=0.0,
            y=0.0,
            yaw=0.0,
            vx=self.v,
            vy=0.0,
            yaw_rate=0.0,
            ax=self.ax,
            ay=0.0,
            road_wheel_angle=0.0,
            steering_wheel_angle=0.0,
        )
