"""Longitudinal control: target acceleration to brake deceleration demand and drive torque.

Feedforward from the inverse longitudinal model (effective mass, drag, rolling resistance, brake
gain) plus a PI correction on the acceleration error. The brake answers after a dead time and a
build-up (the paper's tau1 and tau2), which a plain PI would integrate into overshoot; the
correction therefore sees the error of a Smith predictor: the measured acceleration plus what
the brake model says is still on its way (command minus the model's delayed response). During
the delays that error stays near zero, so nothing winds up; after them the integrator removes
the model mismatch. The integrator is also frozen while the output saturates (anti-windup).
The target is clipped to +-ax_limit, the longitudinal share of the friction circle left by the
planner, before anything else.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from itertools import islice

from controller.types import EgoState
from controller.vehicle import VehicleConfig


@dataclass(frozen=True)
class LongitudinalConfig:
    dt: float = 0.01  # controller period, s
    kp: float = 0.1  # proportional gain on the predictor's acceleration error, -
    ki: float = 1.5  # integral gain, 1/s
    correction_limit: float = 1.5  # largest PI correction, m/s^2
    settled_brake: float = 0.3  # brake model counts as settled below this pending demand, m/s^2
    standstill_speed: float = 0.1  # below this (and no positive target) the car is held, m/s
    standstill_brake: float = 3.0  # brake demand that holds the car at rest, m/s^2

    def __post_init__(self) -> None:
        for name in ("dt", "correction_limit", "settled_brake", "standstill_speed"):
            if not getattr(self, name) > 0:
                raise ValueError(
                    f"LongitudinalConfig.{name}: must be positive, got {getattr(self, name)!r}"
                )
        for name in ("kp", "ki", "standstill_brake"):
            if not getattr(self, name) >= 0:
                raise ValueError(
                    f"LongitudinalConfig.{name}: must be >= 0, got {getattr(self, name)!r}"
                )


class LongitudinalController:
    """Tracks a target acceleration with the brake and the drive torque."""

    def __init__(self, config: LongitudinalConfig, vehicle: VehicleConfig) -> None:
        self.config = config
        self.vehicle = vehicle
        self._delay_steps = int(round(vehicle.brake_dead_time / config.dt))
        self._build_steps = max(1, int(round(vehicle.brake_build_up / config.dt)))
        self.reset()

    def reset(self) -> None:
        """Forgets the integrator and the brake history (the brake is released)."""
        self._integral = 0.0
        self._history: deque[float] = deque(
            [0.0] * (self._delay_steps + self._build_steps),
            maxlen=self._delay_steps + self._build_steps,
        )
        self._brake_cmd = 0.0

    def _brake_model(self) -> float:
        """Demand the brake realises now: past commands delayed by the dead time, then ramped over
        the build-up (a moving average over the build-up time turns a step into that ramp)."""
        return sum(islice(self._history, 0, self._build_steps)) / self._build_steps

    def step(self, ego: EgoState, a_target: float, ax_limit: float) -> tuple[float, float]:
        """One cycle: (brake deceleration demand >= 0, drive torque) for the target acceleration."""
        if not (math.isfinite(a_target) and math.isfinite(ax_limit)) or ax_limit < 0.0:
            raise ValueError(
                f"LongitudinalController.step: a_target {a_target!r} must be finite and "
                f"ax_limit {ax_limit!r} finite and >= 0"
            )
        cfg, veh = self.config, self.vehicle
        target = min(max(a_target, -ax_limit), ax_limit)
        speed = max(ego.vx, 0.0)
        coast = -veh.resistance_force(speed) / veh.effective_mass  # acceleration with no input

        if speed < cfg.standstill_speed and target <= 0.0:
            self._integral = 0.0
            demand = max(cfg.standstill_brake, -target / veh.brake_gain)
            demand = min(demand, veh.max_brake_decel)
            self._history.append(demand)
            self._brake_cmd = demand
            return demand, 0.0

        pending = veh.brake_gain * (self._brake_cmd - self._brake_model())
        error = target - ego.ax + pending
        correction = cfg.kp * error + self._integral
        command = target + min(max(correction, -cfg.correction_limit), cfg.correction_limit)

        brake, torque = 0.0, 0.0
        if command < coast:
            brake = (coast - command) / veh.brake_gain
        else:
            torque = (command - coast) * veh.effective_mass * veh.wheel_radius
        saturated_low = brake > veh.max_brake_decel
        saturated_high = torque > veh.max_drive_torque
        brake = min(brake, veh.max_brake_decel)
        torque = min(torque, veh.max_drive_torque)

        settled = abs(self._brake_cmd - self._brake_model()) < cfg.settled_brake
        winds_further = (saturated_low and error < 0.0) or (saturated_high and error > 0.0)
        if settled and not winds_further:
            limit = cfg.correction_limit
            self._integral = min(max(self._integral + cfg.ki * error * cfg.dt, -limit), limit)
        self._history.append(brake)
        self._brake_cmd = brake
        return brake, torque
