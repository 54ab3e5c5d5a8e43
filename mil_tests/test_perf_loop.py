"""Issue 18, the Python loop and the planner: the path QP's work is bounded on the bench's
problems, and the MPC's direct solver calls give the documented interface's commands bit for bit.

No time is measured here (speed is `mil bench --json`'s); the QP's work is counted in active-set
iterations, a deterministic figure.
"""

from __future__ import annotations

import numpy as np
import pytest
from motion_scaffold import SingleTrack

from controller import path_qp
from controller.lateral_mpc import LateralMpc, LateralMpcConfig
from controller.planner import EvasionPlannerQP, PlannerConfig
from controller.vehicle import VehicleConfig
from mil.benchmarks.planner import advance, problems
from mil.scripted_plans import lane_change_plan

VEHICLE = VehicleConfig()
# Active-set iterations one solve may take: four per unknown (the 50 jerks of a 5 s horizon).
# ADMM took up to 5485 on these problems and 4000 (its cap) to give up on an infeasible aim.
ITERATION_BOUND = 200


@pytest.mark.req("PRL-001")
def test_every_bench_solve_ends_in_bounded_iterations_and_every_problem_is_planned(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    solves: list[path_qp.QPSolution] = []
    solve = path_qp.LateralPathQP.solve

    def recording(self, lower, upper, seed_dual=None):
        solution = solve(self, lower, upper, seed_dual)
        solves.append(solution)
        return solution

    monkeypatch.setattr(path_qp.LateralPathQP, "solve", recording)
    config = PlannerConfig()
    planner = EvasionPlannerQP(config, VEHICLE)
    cases = problems()
    planned = replanned = 0
    for _kind, ego, targets, road in cases:
        result = planner.plan(ego, targets, road)
        if not result.feasible:
            continue
        planned += 1
        later = advance(ego, result.plan, config.replan_period, VEHICLE)
        replanned += planner.replan(later, targets, road, result.plan).feasible
    assert planned == len(cases)  # the issue: success rate still 1.0
    assert replanned == planned
    assert len(solves) > len(cases)
    statuses = {s.status for s in solves}
    # an infeasible clearance aim is proven so, never left at an iteration limit
    assert statuses <= {"solved", "primal infeasible"}, statuses
    worst = max(s.iterations for s in solves)
    assert worst <= ITERATION_BOUND, worst


class _DocumentedApi:
    """The extension calls `LateralMpc.step` makes, routed through osqp's documented wrapper
    (`OSQP.update`, `warm_start`, `solve`), to compare against."""

    def __init__(self, solver) -> None:
        self._solver = solver
        self.info = None
        self.solution = None

    def update_data_vec(self, q, l, u) -> None:  # noqa: E741 (OSQP's names)
        self._solver.update(q=q, l=l, u=u)

    def warm_start(self, x, y) -> None:
        assert y is None
        self._solver.warm_start(x=x)

    def solve(self) -> None:
        result = self._solver.solve(raise_error=False)
        self.info, self.solution = result.info, result


def _commands(mpc: LateralMpc, duration: float) -> tuple[list[float], list[str]]:
    lc = lane_change_plan(speed=25.0, width=3.5, ay_peak=3.0, x0=0.0)
    car = SingleTrack(
        mass=VEHICLE.mass,
        iz=VEHICLE.iz,
        lf=VEHICLE.lf,
        lr=VEHICLE.lr,
        cf=VEHICLE.cf,
        cr=VEHICLE.cr,
        steering_lag=VEHICLE.steering_lag,
        steering_rate_limit=VEHICLE.steering_rate_limit,
        steering_ratio=VEHICLE.steering_ratio,
        ax_cmd=-3.0,  # through several speed bands
    )
    commands, statuses = [], []
    while car.t < duration - 1e-9:
        out = mpc.step(car.ego(), lc.plan)
        commands.append(out.steering_wheel_angle)
        statuses.append(mpc.last_status)
        car.step(out.steering_wheel_angle, 0.01)
    return commands, statuses


@pytest.mark.req("PRL-002")
def test_mpc_direct_solver_calls_equal_the_documented_interface() -> None:
    direct = LateralMpc(LateralMpcConfig(), VEHICLE)
    documented = LateralMpc(LateralMpcConfig(), VEHICLE)
    documented._core = _DocumentedApi(documented._solver)
    fast, fast_status = _commands(direct, 5.0)
    slow, slow_status = _commands(documented, 5.0)
    assert len(fast) == 500
    assert fast_status == slow_status
    assert set(fast_status) <= {"solved", "solved inaccurate"}
    assert np.array_equal(np.array(fast), np.array(slow))
    assert np.abs(np.array(fast)).max() > 0.05  # the lane change steers
