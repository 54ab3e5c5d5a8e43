"""The controller's own description of the ego vehicle: geometry and the bicycle-model values.

It is never read from the plant: the geometry comes from the vehicle's drawings, the dynamic
values from the identification procedure (`mil identify`), kept in `vehicle_sedan.toml`.
"""

from __future__ import annotations

from dataclasses import dataclass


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
