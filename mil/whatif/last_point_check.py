"""An independent check of the `limit` profile's online last-point test (issue 15, acceptance 4).

For an envelope cell (mu, speed) the stopped car comes into view far ahead (`view_factor` times
the point-mass last point to brake), so the controller chooses when to act. The plant decides
whether it acted too early: its time-to-brake and time-to-steer (`mil.whatif.criticality`, the
latest fork instants of the unreacting run from which full braking, respectively the best
open-loop steering branch, still avoids) may not lie more than `late` seconds after the trigger.

`python -m mil.whatif.last_point_check [--profile NAME]` prints every cell as JSON lines.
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

LATE = 0.2  # s, how much later than the trigger the plant's best branch may still avoid


@dataclass(frozen=True)
class TriggerCheck:
    mu: float
    speed: float
    trigger: float | None  # s, the controller's first braking or steering cycle
    maneuver: str | None  # the run's manoeuvre
    collision: bool
    ttb: float | None  # s, latest fork from which full braking avoids (None: from none)
    tts: float | None  # s, the same for the best steering branch
    late: float = LATE

    @property
    def plant_last(self) -> float | None:
        """The plant's last instant to act, the later of ttb and tts."""
        return max((t for t in (self.ttb, self.tts) if t is not None), default=None)

    @property
    def not_early(self) -> bool:
        """The controller did not act more than `late` before the plant's last instant (issue
        15, acceptance 4: against the best branch, braking or steering)."""
        last = self.plant_last
        if self.trigger is None or last is None:
            return False
        return last < self.trigger + self.late

    @property
    def braking_last(self) -> float | None:
        """The plant's last instant for braking first: ttb while full braking from the trigger
        still avoids on the plant, else the last instant to steer (issue 14's order: steer only
        where braking cannot avoid)."""
        if self.trigger is not None and self.ttb is not None and self.trigger <= self.ttb:
            return self.ttb
        return self.tts

    @property
    def not_early_braking_first(self) -> bool:
        """The controller did not act more than `late` before `braking_last`."""
        last = self.braking_last
        if self.trigger is None or last is None:
            return False
        return last < self.trigger + self.late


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
    spec: EnvelopeSpec, mu: float, speed: float, profile: str, view_gap: float
) -> TriggerCheck:
    """The trigger of `profile` against the plant's last instant, the car seen at `view_gap`."""
    from mil.fmu_notice import ensure_fmu
    from mil.runner import make_controller, start_plant
    from mil.whatif.session import whatif

    scenario = cell_scenario(spec, mu, speed, view_gap)
    plant, geometry = start_plant(scenario, ensure_fmu())
    try:
        w = whatif(scenario, plant, make_controller(profile), geometry, "trigger", ("none",))
    finally:
        plant.close()
    trigger = w.kpis.get("trigger")
    return TriggerCheck(
        mu,
        speed,
        trigger["t"] if trigger else None,
        w.kpis.get("maneuver"),
        bool(w.kpis["collision"]),
        w.criticality.ttb,
        w.criticality.tts,
    )


def check_envelope(
    profile: str = "limit",
    cells: list[tuple[float, float]] | None = None,
    view_factor: float = 2.5,
) -> list[TriggerCheck]:
    """The check for `cells` (default: every cell of the built-in envelope campaign)."""
    from mil.campaign.envelope import cells as all_cells

    campaign = load_campaign("envelope")
    spec = campaign.envelope
    assert spec is not None
    chosen = all_cells(spec) if cells is None else cells
    return [
        check_cell(spec, mu, v, profile, view_factor * campaign.limits.brake_gap(v, mu))
        for mu, v in chosen
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m mil.whatif.last_point_check")
    parser.add_argument("--profile", default="limit", metavar="NAME")
    args = parser.parse_args(argv)
    checks = check_envelope(args.profile)
    for c in checks:
        derived = {
            "plant_last": c.plant_last,
            "not_early": c.not_early,
            "braking_last": c.braking_last,
            "not_early_braking_first": c.not_early_braking_first,
        }
        print(json.dumps({**asdict(c), **derived}))
    n = len(checks)
    best = sum(c.not_early for c in checks) / n
    first = sum(c.not_early_braking_first for c in checks) / n
    print(
        f"not early by more than {LATE:g} s: {best:.0%} of {n} cells against the best branch, "
        f"{first:.0%} against braking first",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
