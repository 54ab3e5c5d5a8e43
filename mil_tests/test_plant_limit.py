"""The plant's own avoidance limit (`mil.whatif.plant_limit`) against stopping physics."""

from __future__ import annotations

import pytest

from mil.campaign.limits import G
from mil.campaign.spec import load_campaign
from mil.whatif.plant_limit import plant_limit
from models.vehicle_params import load_vehicle_set

SPEED, MU = 25.0, 1.0


@pytest.fixture(scope="module")
def limit():
    campaign = load_campaign("envelope")
    spec = campaign.envelope
    return plant_limit(spec, MU, SPEED, spec.high_factor * campaign.limits.brake_gap(SPEED, MU))


@pytest.mark.req("LIM-001")
def test_braking_limit_lies_between_friction_bounds(limit):
    brakes = load_vehicle_set("sedan").parameters
    tau1, tau2 = brakes["brake_tau1"], brakes["brake_tau2"]
    # No brake stops shorter than the dead time's travel plus the friction-limited distance.
    shortest = SPEED * tau1 + SPEED**2 / (2.0 * MU * G)
    # An ABS that reaches 90 % of mu*g after the whole build-up stops within this.
    longest = SPEED * (tau1 + tau2) + SPEED**2 / (2.0 * 0.9 * MU * G)
    assert shortest <= limit.brake_gap <= longest


@pytest.mark.req("LIM-001")
def test_steering_beats_braking_above_the_point_mass_crossover(limit):
    # Point mass: steering aside by y needs v*sqrt(2y/(mu g)), braking v^2/(2 mu g); steering is
    # shorter above v = 2*sqrt(2 y mu g), 12.1 m/s for y = 1.875 m; at 25 m/s by a wide margin.
    assert limit.steer_gap < 0.75 * limit.brake_gap
    assert limit.gap == limit.steer_gap


@pytest.mark.req("LIM-002")
def test_bench_refuses_an_unknown_profile_before_measuring(capsys):
    from mil.cli import main

    assert main(["bench", "--only", "envelope", "--profile", "fast"]) == 2
    err = capsys.readouterr().err
    assert "--profile fast: unknown; known: limit, paper, r152" in err


def _braking_from_gap(gap: float) -> bool:
    """A fresh run (no fork) of the unreacting approach of the fixture, the driver stamping on the
    brake pedal once the car is `gap` ahead: whether it collides."""
    import dataclasses

    from mil.runner import run_scenario
    from mil.scenario import load_scenario
    from mil.whatif.plant_limit import UNSEEN_GAP
    from models.actors import Trigger
    from models.driver import DriverAction, DriverSpec

    campaign = load_campaign("envelope")
    spec = campaign.envelope
    gap0 = spec.high_factor * campaign.limits.brake_gap(SPEED, MU)
    near_face = gap0 + SPEED * spec.approach_time
    overrides = {
        spec.speed_path: SPEED,
        spec.friction_path: MU,
        spec.gap_path: UNSEEN_GAP,
        spec.x_path: near_face + spec.half_length,
        spec.duration_path: spec.approach_time + gap0 / SPEED + SPEED / (MU * G) + 2.0,
    }
    scenario = load_scenario(spec.scenario, overrides=overrides)
    driver = DriverSpec(Trigger(gap=gap), DriverAction(brake_pedal=1.0))
    scenario = dataclasses.replace(scenario, driver=driver)
    kpis = run_scenario(scenario, plots=False, reference=False).kpis
    return bool(kpis["collision"])


@pytest.mark.req("LIM-043")
def test_braking_gap_is_the_smallest_reveal_gap_braking_avoids_from(limit):
    step = SPEED * 0.01  # one 10 ms step of travel
    assert not _braking_from_gap(limit.brake_gap + 2.0 * step)
    assert _braking_from_gap(limit.brake_gap - 2.0 * step)


@pytest.mark.req("LIM-043")
def test_fine_search_holds_every_candidate_of_mil_whatif():
    from mil.whatif import branches, plant_limit

    assert set(branches.AY_FRACTIONS) <= set(plant_limit.AY_FRACTIONS)
    assert set(branches.PULSES) <= set(plant_limit.PULSES)
    assert 0.0 in plant_limit.BRAKE_SHARES
    assert len(plant_limit.AY_FRACTIONS) * len(plant_limit.PULSES) > 3 * len(branches.PULSES)
