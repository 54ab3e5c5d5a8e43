"""Time-to-brake and time-to-steer from forks: the latest instant from which full braking,
respectively the best steering branch, still avoids every collision.

The forks come from the world without intervention: the run as recorded up to the controller's
first braking or steering cycle (it only kept the lane before), continued by the `none` branch.
On that timeline, a later fork is never better placed, so the latest avoiding instant is found
by bisection over fork steps, to one communication step (10 ms).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mil.loop import Loop
from mil.whatif.branches import STEER_BRANCHES, Brancher
from mil.whatif.laws import HoldLaw
from mil.whatif.timeline import Timeline, run_recorded


@dataclass(frozen=True)
class Criticality:
    ttb: float | None  # s; None: braking avoids from no instant, or there is nothing to avoid
    tts: float | None
    note: str


def latest(k_lo: int, k_hi: int, avoids: Callable[[int], bool]) -> int | None:
    """The largest k in [k_lo, k_hi] with avoids(k), assuming avoids is true up to some k and
    false after it; None when it is false at k_lo."""
    if not avoids(k_lo):
        return None
    if avoids(k_hi):
        return k_hi
    while k_hi - k_lo > 1:
        mid = (k_lo + k_hi) // 2
        if avoids(mid):
            k_lo = mid
        else:
            k_hi = mid
    return k_lo


def undisturbed(timeline: Timeline, k_trigger: int | None, brancher: Brancher) -> Timeline:
    """The run up to `k_trigger`, then no action (the `none` law) to the scenario's end."""
    if k_trigger is None:
        return timeline
    fork = timeline.fork_at(k_trigger, brancher.plant, brancher.make_inputs)
    law = HoldLaw("none", fork.cmd.drive_torque)
    loop = Loop.resume(fork, brancher.plant, brancher.make_inputs, law, sense=False)
    _, rest = run_recorded(loop)
    return timeline.joined(rest)


def criticality(
    timeline: Timeline, k_trigger: int | None, brancher: Brancher, which: tuple[str, ...]
) -> Criticality:
    """`ttb` and/or `tts` (as `which` asks) of a run recorded as `timeline`."""
    world = undisturbed(timeline, k_trigger, brancher)
    last = world.fork_at(world.last_k, brancher.plant, brancher.make_inputs)
    if last.contact is None:
        return Criticality(None, None, "no collision without action: nothing to avoid")
    h = world.h

    def fork(k: int) -> Any:
        return world.fork_at(k, brancher.plant, brancher.make_inputs)

    def brake_avoids(k: int) -> bool:
        f = fork(k)
        law = HoldLaw("brake", 0.0)
        return not brancher.play(
            f, "brake", law, brake=True, settle=True, contact_only=True
        ).collision

    def steer_avoids(k: int) -> bool:
        f = fork(k)
        return any(not brancher.escape(f, n, first_avoiding=True).collision for n in STEER_BRANCHES)

    k_ttb = latest(0, world.last_k, brake_avoids) if "ttb" in which else None
    k_tts = latest(0, world.last_k, steer_avoids) if "tts" in which else None
    return Criticality(
        None if k_ttb is None else k_ttb * h,
        None if k_tts is None else k_tts * h,
        "latest avoiding fork on the run without intervention after its trigger",
    )
