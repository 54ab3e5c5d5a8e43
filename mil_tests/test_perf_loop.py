"""Issue 18, the Python loop and the planner: the path QP's work is bounded on the bench's
problems, its answers are the optimum (by clarabel), and the MPC's direct solver calls give the
documented interface's commands bit for bit.

No time is measured here (speed is `mil bench --json`'s); the QP's work is counted in ADMM
iterations, a deterministic figure.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from motion_scaffold import SingleTrack

from controller import path_qp
from controller.lateral_mpc import LateralMpc, LateralMpcConfig
from controller.planner import EvasionPlannerQP, PlannerConfig
from controller.vehicle import VehicleConfig
from mil.benchmarks.planner import advance, problems
from mil.scripted_plans import lane_change_plan
from mil_tests.test_path_qp import DT, N, _clarabel

VEHICLE = VehicleConfig()
# ADMM iterations a nominal-corridor solve may take: twice the worst measured on these problems
# (105); before issue 18's change its tight-tolerance fallback took up to 5485 on an aimed one.
NOMINAL_ITERATION_BOUND = 200


@dataclasses.dataclass(frozen=True)
class _Solve:
    """One QP solve the planner made: its bounds, its iteration budget (None: the nominal
    corridor's, the solver's own cap) and the answer."""

    lower: np.ndarray
    upper: np.ndarray
    budget: int | None
    solution: path_qp.QPSolution


@pytest.fixture(scope="module")
def bench_solves() -> tuple[int, int, int, list[_Solve]]:
    """Plan and replan every bench problem, recording every QP solve."""
    solves: list[_Solve] = []
    solve = path_qp.LateralPathQP.solve

    def recording(self, lower, upper, seed, seed_dual=None, max_iter=None):
        solution = solve(self, lower, upper, seed, seed_dual, max_iter)
        solves.append(_Solve(lower.copy(), upper.copy(), max_iter, solution))
        return solution

    config = PlannerConfig()
    planner = EvasionPlannerQP(config, VEHICLE)
    cases = problems()
    planned = replanned = 0
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(path_qp.LateralPathQP, "solve", recording)
        for _kind, ego, targets, road in cases:
            result = planner.plan(ego, targets, road)
            if not result.feasible:
                continue
            planned += 1
            later = advance(ego, result.plan, config.replan_period, VEHICLE)
            replanned += planner.replan(later, targets, road, result.plan).feasible
    return len(cases), planned, replanned, solves


@pytest.mark.req("PRL-001")
def test_every_bench_solve_ends_in_bounded_iterations_and_every_problem_is_planned(
    bench_solves,
) -> None:
    cases, planned, replanned, solves = bench_solves
    config = PlannerConfig()
    assert planned == cases  # the issue: success rate still 1.0
    assert replanned == planned
    nominal = [s.solution for s in solves if s.budget is None]
    aimed = [s for s in solves if s.budget is not None]
    assert len(nominal) > 20 and len(aimed) > cases
    # a nominal corridor is solved, in bounded work
    assert {s.status for s in nominal} == {"solved"}
    assert max(s.iterations for s in nominal) <= NOMINAL_ITERATION_BOUND
    # an aimed clearance corridor is solved, proven infeasible or given up at its own budget
    # (the nominal corridor then plans), never run to the solver's cap
    assert {s.budget for s in aimed} == {config.qp_aim_max_iter}
    assert config.qp_aim_max_iter < config.qp_max_iter
    for s in aimed:
        sol = s.solution
        assert sol.iterations <= config.qp_aim_max_iter, sol
        if not sol.solved and sol.status != "primal infeasible":
            assert sol.iterations == config.qp_aim_max_iter, sol.status
    given_up = sum(not s.solution.solved for s in aimed)
    assert given_up <= 0.03 * len(aimed), given_up


@pytest.mark.req("PRL-003")
def test_every_bench_solution_is_the_optimum_and_infeasibility_is_confirmed(
    bench_solves,
) -> None:
    _cases, _planned, _replanned, solves = bench_solves
    config = PlannerConfig()
    assert (config.samples, config.dt) == (N, DT)
    weights = (config.weight_vy, config.weight_ay, config.weight_jerk)
    solved = infeasible = 0
    for i, s in enumerate(solves):
        sol = s.solution
        if not sol.solved and sol.status != "primal infeasible":
            continue  # given up at the aim budget: nothing claimed
        ref = _clarabel(s.lower, s.upper, weights)
        if sol.solved:
            assert str(ref.status) == "Solved", (i, ref.status)
            assert sol.objective == pytest.approx(ref.obj_val, rel=1e-3, abs=1e-9), i
            assert np.all(sol.states >= s.lower - path_qp.BOUND_TOLERANCE), i
            assert np.all(sol.states <= s.upper + path_qp.BOUND_TOLERANCE), i
            solved += 1
        else:
            assert "Infeasible" in str(ref.status), (i, ref.status)
            infeasible += 1
    assert solved > 500, solved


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
    car = SingleTrack.like(VEHICLE, ax_cmd=-3.0)  # through several speed bands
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
