"""The controller's own description of the ego vehicle: geometry, bicycle-model and actuator values.

It is never read from the plant: the geometry comes from the vehicle's drawings, the dynamic
values from the identification procedure (`mil identify`), kept in `vehicle_sedan.toml`
(read by `mil.controller_files`: the controller does no I/O).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from common.constants import G


@dataclass(frozen=True)
class VehicleConfig:
    length: float = 4.85
    width: float = 1.85
    cg_to_front: float = 2.20  # centre of gravity to the front bumper, m
    cg_to_rear: float = 2.65  # centre of gravity to the rear bumper, m
    lf: float = 1.25  # centre of gravity to the front axle, m
    lr: float = 1.60  # centre of gravity to the rear axle, m
    mass: float = 1600.0
    iz: float = 2800.0  # yaw inertia, kg m^2
    cf: float = 1.0e5  # front axle cornering stiffness, N/rad
    cr: float = 1.2e5  # rear axle cornering stiffness, N/rad
    steering_ratio: float = 16.0  # steering-wheel angle per road-wheel angle
    steering_lag: float = 0.05  # first-order time constant, command to road-wheel angle, s
    steering_rate_limit: float = 0.5  # road-wheel angle rate limit, rad/s
    max_road_wheel_angle: float = 0.5  # rad
    wheel_radius: float = 0.31  # effective rolling radius, m
    rotating_mass: float = 40.0  # translational equivalent of the rotating parts, kg
    drag_area: float = 0.65  # drag coefficient times frontal area, m^2
    air_density: float = 1.2  # kg/m^3
    rolling_resistance: float = 0.012  # rolling resistance coefficient, -
    brake_gain: float = 1.0  # realised braking deceleration per demanded deceleration, -
    brake_dead_time: float = 0.35  # s
    brake_build_up: float = 0.3  # time for a full-range demand step to build up, s
    max_brake_decel: float = 10.0  # largest brake demand the brake system takes, m/s^2
    max_drive_torque: float = 4000.0  # at the driven axle, N m

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"VehicleConfig.{f.name}: must be finite, got {value!r}")
            if value < 0.0 or (value == 0.0 and f.name not in _MAY_BE_ZERO):
                raise ValueError(f"VehicleConfig.{f.name}: must be positive, got {value!r}")

    @property
    def wheelbase(self) -> float:
        return self.lf + self.lr

    @property
    def effective_mass(self) -> float:
        """Mass the longitudinal forces accelerate, rotating parts included."""
        return self.mass + self.rotating_mass

    @property
    def resistance_decel(self) -> tuple[float, float]:
        """(c, r): the drag c v^2 (c in 1/m) and the rolling resistance r (m/s^2) as
        decelerations of the effective mass (what a braking prediction adds to the brakes)."""
        m = self.effective_mass
        return (
            0.5 * self.air_density * self.drag_area / m,
            self.rolling_resistance * self.mass * G / m,
        )

    def resistance_force(self, speed: float) -> float:
        """Aerodynamic drag plus rolling resistance at a forward speed, N (opposing motion)."""
        drag = 0.5 * self.air_density * self.drag_area * speed * abs(speed)
        rolling = self.rolling_resistance * self.mass * G * math.copysign(1.0, speed)
        return drag + (rolling if speed != 0.0 else 0.0)


_MAY_BE_ZERO = frozenset({"rotating_mass", "drag_area", "rolling_resistance", "brake_dead_time"})
