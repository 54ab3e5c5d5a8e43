"""An independent check of the `limit` profile's online last-point test (issue 15, acceptance 4).

For an envelope cell (mu, speed) the stopped car comes into view far ahead (`view_factor` times
the point-mass last point to brake), so the controller chooses when to act. The plant decides
whether it acted too early: on the run without intervention after the trigger, each what-if
branch of `mil.whatif.branches` (full braking, the best steering and braking-and-steering
candidates to either side) is played from `late` seconds after the trigger; the trigger is not
early when none of them clears the car by its margin (1 m for braking, the `limit` profile's
`brake_margin`; 0.3 m for a steering branch, its planner's `extra_margin`). With `times`, the
plant's own time-to-brake and time-to-steer (`mil.whatif.criticality`: the latest instants from
which braking, respectively the best steering branch, avoids contact) are given as well.

`python -m mil.whatif.last_point_check [--profile NAME] [--no-times]` prints every cell as JSON
lines and the share of cells whose trigger is not early.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

from common.constants import G
from mil.campaign.spec import EnvelopeSpec, load_campaign

if TYPE_CHECKING:
    from mil.scenario import Scenario

LATE = 0.2  # s, how much later than the trigger the plant's best branch may no longer avoid
BRAKE_MARGIN = 1.0  # m, the clearance a braking branch must keep to count as avoiding
STEER_MARGIN = 0.3  # m, the clearance a steering branch must keep to count as avoiding
SHARE = 0.9  # acceptance 4: in at least this share of the envelope's cells


@dataclass(frozen=True)
class LaterBranch:
    """One what-if branch played from `late` after the trigger."""

    name: str
    collision: bool
    min_distance: float | None  # m, None: never near the car
    valid: bool  # on the road and within the friction tolerance throughout

    @property
    def clears(self) -> bool:
        """It avoids the car by its margin (a steering branch only while valid)."""
        if self.collision or (self.name != "brake" and not self.valid):
            return False
        margin = BRAKE_MARGIN if self.name == "brake" else STEER_MARGIN
        return self.min_distance is None or self.min_distance >= margin


@dataclass(frozen=True)
class TriggerCheck:
    mu: float
    speed: float
    trigger: float | None  # s, the controller's first braking or steering cycle
    maneuver: str | None  # the run's manoeuvre
    collision: bool
    later: tuple[LaterBranch, ...]  # the branches from trigger + late (none: contact before)
    ttb: float | None = None  # s, latest fork from which full braking avoids (None: none/asked)
    tts: float | None = None  # s, the same for the best steering branch
    late: float = LATE

    @property
    def clearing(self) -> tuple[str, ...]:
        """The branches that still clear the car by their margin from `late` after the trigger."""
        return tuple(b.name for b in self.later if b.clears)

    @property
    def not_early(self) -> bool:
        """Issue 15, acceptance 4: at the trigger, the best branch from `late` later collides or
        clears by less than the margin."""
        return self.trigger is not None and not self.clearing


def cell_scenario(spec: EnvelopeSpec, mu: float, speed: float, gap: float) -> Scenario:
    """The envelope's stopped-car scenario of one cell, the car seen at `gap`, long enough to
    stop from `speed` at mu*g and 3 s more."""
    from mil.scenario import load_scenario

    overrides = {
        spec.speed_path: speed,
        spec.friction_path: mu,
        spec.gap_path: gap,
        spec.x_path: gap + speed * spec.approach_time + spec.half_length,
        spec.duration_path: spec.approach_time + gap / speed + speed / (mu * G) + 3.0,
    }
    return load_scenario(spec.scenario, overrides=overrides)


def check_cell(
    spec: EnvelopeSpec, mu: float, speed: float, profile: str, view_gap: float, times: bool
) -> TriggerCheck:
    """The trigger of `profile` against the plant's branches, the car seen at `view_gap`."""
    from mil.fmu_notice import ensure_fmu
    from mil.kpis import compute_kpis
    from mil.loop import Loop
    from mil.runner import make_controller, start_plant
    from mil.whatif.branches import STEER_BRANCHES, Brancher
    from mil.whatif.criticality import criticality, undisturbed
    from mil.whatif.reference import trigger_step
    from mil.whatif.timeline import run_recorded
    from models.plant import PlantInputs

    scenario = cell_scenario(spec, mu, speed, view_gap)
    plant, geometry = start_plant(scenario, ensure_fmu())
    try:
        loop = Loop(scenario, plant, PlantInputs, make_controller(profile), geometry)
        rec, timeline = run_recorded(loop)
        kpis = compute_kpis(scenario, rec, 0.0, geometry)
        brancher = Brancher(plant, PlantInputs, plant.vehicle)
        k = trigger_step(kpis, timeline.h)
        later: tuple[LaterBranch, ...] = ()
        if k is not None:
            world = undisturbed(timeline, k, brancher)
            k_late = k + round(LATE / timeline.h)
            if k_late <= world.last_k:
                fork = world.fork_at(k_late, plant, PlantInputs)
                outcomes = [brancher.reference(fork, "brake")]
                outcomes += [brancher.escape(fork, n) for n in STEER_BRANCHES]
                later = tuple(
                    LaterBranch(
                        o.name, o.collision, o.min_distance, o.on_road and o.within_friction
                    )
                    for o in outcomes
                )
        crit = criticality(timeline, k, brancher, ("ttb", "tts")) if times else None
    finally:
        plant.close()
    trigger = kpis.get("trigger")
    return TriggerCheck(
        mu,
        speed,
        trigger["t"] if trigger else None,
        kpis.get("maneuver"),
        bool(kpis["collision"]),
        later,
        crit.ttb if crit else None,
        crit.tts if crit else None,
    )


def check_envelope(
    profile: str = "limit",
    cells: list[tuple[float, float]] | None = None,
    view_factor: float = 2.5,
    times: bool = False,
) -> list[TriggerCheck]:
    """The check for `cells` (default: every cell of the built-in envelope campaign)."""
    from mil.campaign.envelope import cells as all_cells

    campaign = load_campaign("envelope")
    spec = campaign.envelope
    assert spec is not None
    chosen = all_cells(spec) if cells is None else cells
    return [
        check_cell(spec, mu, v, profile, view_factor * campaign.limits.brake_gap(v, mu), times)
        for mu, v in chosen
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m mil.whatif.last_point_check")
    parser.add_argument("--profile", default="limit", metavar="NAME")
    parser.add_argument(
        "--no-times", action="store_true", help="skip the plant's ttb and tts (faster)"
    )
    args = parser.parse_args(argv)
    checks = check_envelope(args.profile, times=not args.no_times)
    for c in checks:
        print(json.dumps({**asdict(c), "clearing": c.clearing, "not_early": c.not_early}))
    n = len(checks)
    met = sum(c.not_early for c in checks)
    print(
        f"not early by more than {LATE:g} s: {met} of {n} cells ({met / n:.0%}; "
        f"acceptance 4 asks >= {SHARE:.0%})",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
