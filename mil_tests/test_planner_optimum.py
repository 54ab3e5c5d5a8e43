"""The evasive planner's path is the optimum of eq. (10) for its design weights, by SciPy.

The planner (default configuration) plans a lane change around a stationary car 45 m ahead at
25 m/s. Its QP's bounds are recorded; the same problem is then solved here independently: the
jerk samples are the only unknowns (positions, speeds and accelerations follow from them by the
exact piecewise-constant-jerk integration, PAPER_NOTES eq. 17 corrected), the cost is
T * sum(p v^2 + q a^2 + r j^2) with the design weights typed below (DESIGN.md, "Planner"), and
SciPy's SLSQP minimises it under the recorded bounds from a zero start.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from controller.planner import EvasionPlannerQP, PlannerConfig
from controller.types import EgoState, MotionClass, ObjectClass, RoadInfo, Target
from controller.vehicle import VehicleConfig

# The planner's design weights (DESIGN.md): p on v_y^2, q on a_y^2, r on j_y^2.
WEIGHTS = (1.0, 1.0, 0.1)
VEHICLE = VehicleConfig()
SPEED, GAP = 25.0, 45.0


def _planned(config: PlannerConfig):
    """The planner's result and (lower, upper, solution) of every QP it solved."""
    planner = EvasionPlannerQP(config, VEHICLE)
    solved = []
    solve = planner.qp.solve

    def recording(lower, upper, seed, seed_dual=None, max_iter=None):
        solution = solve(lower, upper, seed, seed_dual, max_iter)
        solved.append((lower.copy(), upper.copy(), solution))
        return solution

    planner.qp.solve = recording
    ego = EgoState(0.0, -VEHICLE.cg_to_front, 0.0, 0.0, SPEED, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    car = Target(
        1, GAP + 2.25, 0.0, 0.0, 0.0, 0.0, 0.0, 4.5, 1.9, 0.0,
        ObjectClass.CAR, MotionClass.STATIONARY, GAP,
    )  # fmt: skip
    result = planner.plan(ego, (car,), RoadInfo(3.5, 1, 0, 1.0))
    return result, solved


def _states(jerk: np.ndarray, start: np.ndarray, dt: float) -> np.ndarray:
    """(n, 4) states y, v, a, j from the jerks of the n - 1 intervals and the start (y, v, a)."""
    y, v, a = start
    out = np.empty((jerk.size + 1, 4))
    for k in range(jerk.size + 1):
        j = jerk[k] if k < jerk.size else 0.0
        out[k] = y, v, a, j
        y, v, a = y + v * dt + a * dt**2 / 2 + j * dt**3 / 6, v + a * dt + j * dt**2 / 2, a + j * dt
    return out


def cost(states: np.ndarray, dt: float) -> float:
    p, q, r = WEIGHTS
    v, a, j = states[:, 1], states[:, 2], states[:-1, 3]
    return float(dt * (p * v @ v + q * a @ a + r * j @ j))


def reference_optimum(lower: np.ndarray, upper: np.ndarray, dt: float) -> np.ndarray:
    """The states minimising `cost` within the bounds (start fixed by the bounds of sample 0)."""
    n = lower.shape[0]
    start = lower[0, :3]
    base = _states(np.zeros(n - 1), start, dt)
    basis = np.stack([_states(np.eye(n - 1)[i], start, dt) - base for i in range(n - 1)], -1)
    p, q, r = WEIGHTS
    hess = 2 * dt * (p * basis[:, 1].T @ basis[:, 1] + q * basis[:, 2].T @ basis[:, 2])
    hess += 2 * dt * r * np.eye(n - 1)
    grad = 2 * dt * (p * basis[:, 1].T @ base[:, 1] + q * basis[:, 2].T @ base[:, 2])
    rows = basis[1:, :3].reshape(-1, n - 1)
    lo = (lower[1:, :3] - base[1:, :3]).ravel()
    hi = (upper[1:, :3] - base[1:, :3]).ravel()
    result = minimize(
        lambda j: 0.5 * j @ hess @ j + grad @ j,
        np.zeros(n - 1),
        jac=lambda j: hess @ j + grad,
        method="SLSQP",
        bounds=list(zip(lower[:-1, 3], upper[:-1, 3], strict=True)),
        constraints=[
            {"type": "ineq", "fun": lambda j: rows @ j - lo, "jac": lambda j: rows},
            {"type": "ineq", "fun": lambda j: hi - rows @ j, "jac": lambda j: -rows},
        ],
        options={"maxiter": 1000, "ftol": 1e-12},
    )
    assert result.success, result.message
    return _states(result.x, start, dt)


@pytest.mark.req("CHB-006")
def test_planned_path_is_the_optimum_for_the_design_weights() -> None:
    config = PlannerConfig()
    result, solved = _planned(config)
    assert result.feasible, result.reason
    assert solved and all(s.solved for _, _, s in solved)
    for lower, upper, solution in solved:
        ref = reference_optimum(lower, upper, config.dt)
        # 1e-4 relative and 1 mm: both solvers at their tolerances (OSQP polishes the active set)
        assert cost(solution.states, config.dt) == pytest.approx(cost(ref, config.dt), rel=1e-4)
        assert np.abs(solution.states[:, 0] - ref[:, 0]).max() < 1e-3
        assert abs(solution.states[-1, 0] - 3.5) <= config.end_tolerance + 1e-6  # left lane
