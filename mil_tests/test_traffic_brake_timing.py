"""Issue 14, cause 1 of the last worse-than-braking runs: a braking prediction made while the
demand is already commanded counts only the dead time and build-up still ahead.

Expected values by hand (eq. 1's brake: dead time tau1 = 0.35 s, then a linear build-up over
tau2 = 0.3 s, then the deceleration held to standstill).
"""

from __future__ import annotations

import pytest
from controller_fakes import FakePlanner, lead_at, make, simulate, stopped_car

from controller.brake_demand import BrakeDemandLog
from controller.brake_outcome import braking_min_gap
from controller.safety_distance import BrakeTiming
from controller.types import Mode, PlanResult

G = 9.80665


@pytest.mark.req("TRF-015")
@pytest.mark.parametrize(
    "elapsed, a_now, travel",
    [
        # from now: 20 m/s through 0.35 s dead time, then the ramp 0 -> 10 over 0.3 s
        # (20 x 0.3 - 10 x 0.3^2 / 6 = 5.85 m, leaving 18.5 m/s), then 18.5^2 / 20
        (0.0, 0.0, 20.0 * 0.35 + 5.85 + 18.5**2 / 20.0),
        # commanded 0.2 s ago: 0.15 s of dead time left, then the whole ramp
        (0.2, 0.0, 20.0 * 0.15 + 5.85 + 18.5**2 / 20.0),
        # commanded 0.5 s ago, the brake at 5 m/s^2 half way up its ramp: 0.15 s of ramp left,
        # 5 -> 10 (20 x 0.15 - 5 x 0.15^2 / 2 - 5 x 0.15^2 / 6 = 2.925 m, 18.875 m/s left)
        (0.5, 5.0, 2.925 + 18.875**2 / 20.0),
        # long since commanded but the brake still at 5 (slower than assumed): the rest of the
        # ramp at the build-up rate 10 / 0.3 s, as for the case above
        (2.0, 5.0, 2.925 + 18.875**2 / 20.0),
        # long since commanded and reached: v^2 / 2a only
        (2.0, 10.0, 20.0**2 / 20.0),
    ],
)
def test_braking_prediction_counts_only_the_dead_time_and_build_up_left(elapsed, a_now, travel):
    timing = BrakeTiming(tau1=0.35, tau2=0.3, t_driver=1.2, elapsed=elapsed)
    gap = braking_min_gap(stopped_car(60.0), 20.0, a_now, 10.0, timing)
    assert gap == pytest.approx(60.0 - travel, abs=0.25)  # the prediction samples at 0.02 s


@pytest.mark.req("TRF-015")
def test_demand_log_gives_the_time_since_the_demand_reached_a_level():
    log = BrakeDemandLog(window=1.0)
    for k in range(50):  # 0.5 s at 4 m/s^2, then 15 from 0.5 s on
        log.record(0.01 * k, 4.0 if k < 20 else 15.0)
    t = 0.49
    assert log.elapsed(t, 9.0) == pytest.approx(0.29)  # at or above 9 since 0.20 s
    assert log.elapsed(t, 4.0) == pytest.approx(0.49)  # at or above 4 since 0.00 s
    assert log.elapsed(t, 16.0) == 0.0  # never commanded
    log.record(0.5, 0.0)  # released: the dead time starts again
    assert log.elapsed(0.5, 4.0) == 0.0
    for k in range(300):
        log.record(0.51 + 0.01 * k, 15.0)
    assert log.elapsed(3.5, 15.0) == pytest.approx(1.0)  # capped at the window


class FailsFirstReplan(FakePlanner):
    """Plans the fake lane change; its first replan finds no path, every fresh plan does."""

    def __init__(self) -> None:
        super().__init__(True)
        self.replans = 0

    def replan(self, ego, targets, road, previous) -> PlanResult:
        self.replans += 1
        if self.replans == 1:
            return PlanResult(False, "fake: the first replan fails")
        return PlanResult(True, "fake replan", previous)


@pytest.mark.req("TRF-015")
def test_full_braking_taken_after_an_evasion_is_not_dropped_as_its_brake_builds_up():
    # 20 m/s, a stopped car 37 m ahead: braking at 7 (0.5 x 20 + 400/14 = 38.6 m) cannot avoid,
    # so the controller steers; the first replan (0.1 s on, 2 m nearer) fails, and braking at
    # the friction limit (0.5 x 20 + 400 / 2g = 30.4 m < 35 m) avoids, so it brakes. The brake
    # then builds up: the prediction must not restart its dead time every cycle and turn back to
    # steering (a fresh evasion is on offer the whole time; before the fix it steered at 0.33 s).
    controller, planner, lateral, _ = make(FailsFirstReplan())
    run = simulate(controller, [lead_at(37.0, 0.0)], 20.0, 4.0, lateral=lateral)
    assert run.sequence() == [Mode.STEER, Mode.FULL_BRAKE]
    k = run.first(Mode.FULL_BRAKE)
    assert "friction limit avoids" in run.diagnostics[k].reason
    assert all(d.extra["limit_gap"] >= 0.0 for d in run.diagnostics[k:])
    assert min(run.gaps) > 0.0 and run.ego[-1].vx == 0.0
