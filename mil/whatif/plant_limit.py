"""The plant's own avoidance limit for a stopped car in the ego lane: the smallest reveal gap from
which the best open-loop branch (full braking, or the best steering or braking-and-steering
candidate of a finer search than `mil.whatif.branches`') still avoids it.

It is measured on the plant, not from a formula: the ego approaches at constant speed without
reacting, and the latest fork instant from which braking (`ttb`) or steering (`tts`) still avoids
is found by bisection to one 10 ms step (`mil.whatif.criticality`). A reveal at gap g puts the ego
in the state the approach has when its front is g from the obstacle, so this bisection over fork
instants is a bisection on the reveal gap, and the gap at the later of the two instants is the
smallest avoidable reveal gap, to within one step of travel (v * 10 ms). It includes the plant's
actuator delays, body yaw and drag; it excludes perception: a branch acts at the fork instant.

The steering search (`FineBrancher`) tries every wheel amplitude of `AY_FRACTIONS` (the pulse's
kinematic lateral acceleration as a share of mu*g) with every pulse length of `PULSES`, each
with the brake demands of `BRAKE_SHARES` (of mu*g) beside it, and with full braking (the
`brake_steer_*` branches): 5 x 8 x 3 candidates per side, a superset of the 12 of `mil whatif`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from common.constants import G
from mil.campaign.spec import EnvelopeSpec
from mil.loop import Fork
from mil.whatif.branches import MAX_WHEEL, Brancher
from mil.whatif.laws import SteerLaw

UNSEEN_GAP = 0.5  # m: the controller sees the obstacle only at contact, so it never reacts
AY_FRACTIONS = (2.0, 1.6, 1.2, 1.0, 0.8)  # of mu*g: the pulse's kinematic (no understeer) a_y
PULSES = (0.3, 0.4, 0.5, 0.6, 0.75, 0.9, 1.1, 1.3)  # s, each of the two steering pulses
BRAKE_SHARES = (0.0, 0.3, 0.6)  # of mu*g, the brake demand beside the steering


class FineBrancher(Brancher):
    """The what-if brancher with the finer steering search of this module."""

    def candidates(self, fork: Fork, name: str, side: float) -> list[SteerLaw]:
        """Straight ahead first, then every amplitude, pulse and (without full braking) brake
        share; the strongest first (near the limit the first that avoids is found sooner)."""
        straight = super().candidates(fork, name, side)[0]
        out = fork.out
        v = max(math.hypot(out.vx, out.vy), 1.0)
        mu = fork.scenario.road.mu_at(out.x + fork.geometry.lf * math.cos(out.yaw))
        shares = (0.0,) if name.startswith("brake_") else BRAKE_SHARES
        laws = [straight]
        for share in shares:
            for f in AY_FRACTIONS:
                wheel = min(self.steering_ratio * self.wheelbase * f * mu * G / v**2, MAX_WHEEL)
                laws += [
                    replace(straight, amplitude=side * wheel, pulse=p, brake_decel=share * mu * G)
                    for p in PULSES
                ]
        return laws


@dataclass(frozen=True)
class PlantLimit:
    brake_gap: float | None  # m, the gap at ttb; None: braking avoids from no instant
    steer_gap: float | None  # m, the gap at tts (best steering or braking-and-steering branch)
    speed: float  # m/s, ego speed when the approach starts

    @property
    def gap(self) -> float | None:
        """The smallest reveal gap any open-loop branch avoids from (None: none does)."""
        return min((g for g in (self.brake_gap, self.steer_gap) if g is not None), default=None)


def plant_limit(spec: EnvelopeSpec, mu: float, speed: float, gap0: float) -> PlantLimit:
    """The plant's limit of the envelope cell (mu, speed), the obstacle placed `gap0` ahead of the
    point where the approach ends (`gap0` must exceed the limit). The run lasts long enough for
    braking at the friction limit from anywhere on the approach to come to rest."""
    from mil.loop import Loop, LoopConfig
    from mil.runner import make_controller, start_plant
    from mil.scenario import load_scenario
    from mil.whatif.criticality import criticality
    from mil.whatif.timeline import run_recorded
    from models.plant import PlantInputs

    near_face = gap0 + speed * spec.approach_time
    overrides = {
        spec.speed_path: speed,
        spec.friction_path: mu,
        spec.gap_path: UNSEEN_GAP,
        spec.x_path: near_face + spec.half_length,
        spec.duration_path: spec.approach_time + gap0 / speed + speed / (mu * G) + 2.0,
    }
    scenario = load_scenario(spec.scenario, overrides=overrides)
    plant, geometry = start_plant(scenario)
    try:
        loop = Loop(scenario, plant, PlantInputs, make_controller("paper"), geometry, LoopConfig())
        rec, timeline = run_recorded(loop)
        brancher = FineBrancher(plant, PlantInputs, plant.vehicle)
        found = criticality(timeline, None, brancher, ("ttb", "tts"))
    finally:
        plant.close()
    t, x_front = rec.data["t"], rec.data["x_front"]

    def gap_at(instant: float | None) -> float | None:
        if instant is None:
            return None
        return near_face - float(x_front[round(instant / float(t[1] - t[0]))])

    return PlantLimit(gap_at(found.ttb), gap_at(found.tts), speed)
