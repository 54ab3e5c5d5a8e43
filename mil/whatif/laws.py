"""The fixed command laws that replace the controller in a what-if branch.

Each is a `ControllerLike` that reads only the ego's measured state: the branches are what the
plant could do from the fork, not what a controller would decide. Braking in every branch goes
through the driver's fully pressed brake pedal (`models.driver.FULL_PEDAL_DECEL`, the brake
system's full demand), so that a `brake` branch from T is the same thing as a driver who stamps
on the pedal at T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.types import ActuatorCommand, ControllerInput, Diagnostics, Mode
from models.actors import Trigger
from models.driver import Driver, DriverAction, DriverSpec

WHEEL_RANGE = 20.0  # rad, the plant's steering-wheel command range (fmu_src/variables.csv)


def full_brake_driver(t: float) -> Driver:
    """A driver who presses the brake pedal fully from t on (and does nothing else)."""
    return Driver(DriverSpec(Trigger(time=t), DriverAction(brake_pedal=1.0)))


def _diag(name: str) -> Diagnostics:
    return Diagnostics(mode=Mode.NORMAL, reason=f"what-if branch {name}: controller off")


@dataclass(frozen=True)
class HoldLaw:
    """`none` and `brake`: the steering wheel held where it is, no brake command and the drive
    torque at `drive_torque` (the one applied before the fork for `none`, 0 for `brake`, as a
    controller that hands over to the driver commands)."""

    name: str
    drive_torque: float

    def step(self, inp: ControllerInput) -> tuple[ActuatorCommand, Diagnostics]:
        cmd = ActuatorCommand(inp.ego.steering_wheel_angle, 0.0, self.drive_torque)
        return cmd, _diag(self.name)


@dataclass(frozen=True)
class SteerLaw:
    """An open-loop escape: from `t0` the steering wheel goes `amplitude` (rad, signed: positive
    turns left) off its angle at the fork for `pulse` s, as far the other way for `pulse` s, then
    holds the road's heading (a proportional heading hold with time constant `heading_tau`, the
    wheel base `wheelbase` and the steering ratio turning a heading error into a wheel angle).
    `brake_decel` (m/s^2) is a brake demand held throughout, through the brake system as a
    controller's (a share of the friction for braking beside the steering)."""

    name: str
    t0: float
    wheel0: float
    amplitude: float
    pulse: float
    steering_ratio: float
    wheelbase: float
    heading_tau: float = 0.5
    brake_decel: float = 0.0

    def step(self, inp: ControllerInput) -> tuple[ActuatorCommand, Diagnostics]:
        ego = inp.ego
        dt = ego.t - self.t0
        if dt < self.pulse - 1e-9:
            wheel = self.wheel0 + self.amplitude
        elif dt < 2.0 * self.pulse - 1e-9:
            wheel = self.wheel0 - self.amplitude
        else:
            v = max(math.hypot(ego.vx, ego.vy), 2.0)
            wheel = -self.steering_ratio * self.wheelbase * ego.yaw / (v * self.heading_tau)
            wheel = min(max(wheel, -WHEEL_RANGE), WHEEL_RANGE)  # slow and turned: past the stop
        return ActuatorCommand(wheel, self.brake_decel, 0.0), _diag(self.name)
