"""The lateral piecewise-jerk QP against clarabel on an independent formulation (issue 4, 3)."""

from __future__ import annotations

import clarabel
import numpy as np
import osqp
import pytest
import scipy.sparse as sp

from controller.path_qp import BOUND_TOLERANCE, LateralPathQP, lane_change_profile, reach_bound

N, DT = 51, 0.1
WEIGHTS = ((1.0, 1.0, 0.1), (0.3, 2.0, 0.5), (2.0, 0.5, 0.05), (1.0, 0.2, 1.0))


def _random_bounds(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A corridor like an evasion's: a window to clear, road edges, an end lane, limits."""
    side = float(rng.choice([-1.0, 1.0]))
    v_lim, a_lim, j_lim = rng.uniform(1.5, 4.0), rng.uniform(2.0, 8.0), rng.uniform(4.0, 20.0)
    lower = np.tile([-1.0, -v_lim, -a_lim, -j_lim], (N, 1))
    upper = np.tile([4.5, v_lim, a_lim, j_lim], (N, 1))
    if side < 0:
        lower[:, 0], upper[:, 0] = -4.5, 1.0
    k0 = int(rng.integers(8, 30))
    k1 = min(N - 2, k0 + int(rng.integers(2, 12)))
    need = rng.uniform(0.5, 2.8)
    if side > 0:
        lower[k0 : k1 + 1, 0] = need
        lower[k0 : k1 + 1, 1] = 0.0
    else:
        upper[k0 : k1 + 1, 0] = -need
        upper[k0 : k1 + 1, 1] = 0.0
    y_end = side * float(rng.choice([0.0, 3.5])) if need < 1.0 else side * 3.5
    tol = rng.uniform(0.05, 0.3)
    lower[-1, :3] = y_end - tol, -0.05, -0.1
    upper[-1, :3] = y_end + tol, 0.05, 0.1
    lower[-1, 3] = upper[-1, 3] = 0.0
    state0 = (rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.4), rng.uniform(-0.8, 0.8))
    lower[0, :3] = upper[0, :3] = state0
    return lower, upper


def _clarabel(lower: np.ndarray, upper: np.ndarray, w: tuple[float, float, float]):
    """The same QP in physical variables [y(N), v(N), a(N), j(N-1)], written out here."""
    p, q, r = w
    n_var = 4 * N - 1
    iy, iv, ia, ij = (
        np.arange(N),
        N + np.arange(N),
        2 * N + np.arange(N),
        3 * N + np.arange(N - 1),
    )
    rows, cols, vals = [], [], []
    row = 0
    for k in range(N - 1):
        for terms in (
            [
                (iy[k + 1], 1.0),
                (iy[k], -1.0),
                (iv[k], -DT),
                (ia[k], -(DT**2) / 2),
                (ij[k], -(DT**3) / 6),
            ],
            [(iv[k + 1], 1.0), (iv[k], -1.0), (ia[k], -DT), (ij[k], -(DT**2) / 2)],
            [(ia[k + 1], 1.0), (ia[k], -1.0), (ij[k], -DT)],
        ):
            for c, v in terms:
                rows.append(row)
                cols.append(c)
                vals.append(v)
            row += 1
    n_eq = row
    lo = np.concatenate([lower[:, 0], lower[:, 1], lower[:, 2], lower[:-1, 3]])
    hi = np.concatenate([upper[:, 0], upper[:, 1], upper[:, 2], upper[:-1, 3]])
    eye = sp.identity(n_var, format="csc")
    a_eq = sp.csc_matrix((vals, (rows, cols)), shape=(n_eq, n_var))
    a = sp.vstack([a_eq, eye, -eye], format="csc")
    b = np.concatenate([np.zeros(n_eq), hi, -lo])
    diag = np.concatenate([np.zeros(N), np.full(N, p), np.full(N, q), np.full(N - 1, r)])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solver = clarabel.DefaultSolver(
        sp.diags(2.0 * DT * diag, format="csc"),
        np.zeros(n_var),
        a,
        b,
        [clarabel.ZeroConeT(n_eq), clarabel.NonnegativeConeT(2 * n_var)],
        settings,
    )
    return solver.solve()


@pytest.mark.req("CA-PLN-004")
def test_objective_matches_clarabel_and_infeasibility_agrees() -> None:
    rng = np.random.default_rng(42)
    qps = [LateralPathQP(N, DT, *w) for w in WEIGHTS]
    feasible = infeasible = certified = 0
    iterations = []
    for i in range(320):
        w_i = i % len(WEIGHTS)
        lower, upper = _random_bounds(rng)
        seed = lane_change_profile(np.arange(N) * DT, 0.0, 3.0, lower[0, 0], upper[-1, 0])
        ours = qps[w_i].solve(lower, upper, seed)
        ref = _clarabel(lower, upper, WEIGHTS[w_i])
        ref_ok = str(ref.status) == "Solved"
        ref_infeasible = "Infeasible" in str(ref.status)
        assert ref_ok or ref_infeasible, ref.status
        assert ours.solved == ref_ok, (i, ours.status, ref.status)
        if "infeasible" in ours.status:
            assert ref_infeasible, i  # what OSQP declares infeasible clarabel confirms
            certified += 1
        if ref_ok:
            feasible += 1
            iterations.append(ours.iterations)
            assert ours.objective == pytest.approx(ref.obj_val, rel=1e-3, abs=1e-9), i
        else:
            infeasible += 1
    assert feasible >= 200 and infeasible >= 10, (feasible, infeasible)
    # OSQP may run out of iterations on a barely infeasible problem (no false "solved"), but
    # certifies nearly all of them
    assert certified >= 0.9 * infeasible, (certified, infeasible)
    print(
        "feasible",
        feasible,
        "infeasible",
        infeasible,
        "certified",
        certified,
        "iterations p50/p99/max",
        np.percentile(iterations, [50, 99, 100]),
    )


@pytest.mark.req("CA-PLN-004")
def test_solution_is_exact_piecewise_jerk_integration() -> None:
    rng = np.random.default_rng(3)
    qp = LateralPathQP(N, DT, *WEIGHTS[0])
    checked = 0
    while checked < 20:
        lower, upper = _random_bounds(rng)
        sol = qp.solve(lower, upper, np.zeros((N, 4)))
        if not sol.solved:
            continue
        checked += 1
        y, v, a, j = sol.states.T
        # each step is the exact integration of its constant jerk (to the solver's tolerance)
        h = DT
        assert (
            np.abs(y[1:] - (y[:-1] + v[:-1] * h + a[:-1] * h**2 / 2 + j[:-1] * h**3 / 6)).max()
            < 1e-6
        )
        assert np.abs(v[1:] - (v[:-1] + a[:-1] * h + j[:-1] * h**2 / 2)).max() < 1e-6
        assert np.abs(a[1:] - (a[:-1] + j[:-1] * h)).max() < 1e-6
        # within the bounds to BOUND_TOLERANCE: ADMM's accuracy where polishing fails (1e-3)
        assert np.all(sol.states >= lower - BOUND_TOLERANCE)
        assert np.all(sol.states <= upper + BOUND_TOLERANCE)


@pytest.mark.req("CA-PLN-005")
def test_no_setup_per_solve_and_results_independent_of_history(monkeypatch) -> None:
    rng = np.random.default_rng(8)
    qp = LateralPathQP(N, DT, *WEIGHTS[0])
    calls = []
    monkeypatch.setattr(osqp.OSQP, "setup", lambda *a, **k: calls.append(1))
    problems = [_random_bounds(rng) for _ in range(6)]
    seed = np.zeros((N, 4))
    first = qp.solve(*problems[0], seed)
    for lower, upper in problems[1:]:
        qp.solve(lower, upper, seed)
    again = qp.solve(*problems[0], seed)
    assert calls == []
    assert first.solved == again.solved
    assert np.array_equal(first.states, again.states)
    assert first.objective == again.objective


@pytest.mark.req("CA-PLN-005")
def test_lane_change_profile_is_the_jerk_limited_move() -> None:
    t = np.arange(0.0, 4.0, 1e-3)
    dy, duration = 3.5, 2.4
    prof = lane_change_profile(t, 0.5, duration, 0.2, 0.2 + dy)
    assert prof[0, 0] == 0.2 and prof[-1, 0] == pytest.approx(0.2 + dy, abs=1e-12)
    assert np.abs(prof[:, 2]).max() == pytest.approx(8 * dy / duration**2, rel=1e-3)
    assert np.abs(prof[:, 1]).max() == pytest.approx(2 * dy / duration, rel=1e-3)
    assert np.abs(prof[:, 3]).max() == pytest.approx(32 * dy / duration**3, rel=1e-12)
    # consistent derivatives (integrate the jerk numerically)
    assert np.allclose(np.gradient(prof[:, 0], t), prof[:, 1], atol=1e-3)
    assert np.allclose(np.cumsum(prof[:, 2]) * 1e-3, prof[:, 1], atol=2e-2)


@pytest.mark.req("CA-PLN-009")
def test_reach_bound_is_never_below_a_feasible_motion() -> None:
    rng = np.random.default_rng(9)
    t = np.arange(N) * DT
    for _ in range(200):
        v_max, a_max, j_max = rng.uniform(1, 4), rng.uniform(2, 8), rng.uniform(4, 20)
        v0, a0 = rng.uniform(-1, 1) * v_max, rng.uniform(-1, 1) * a_max
        bound = reach_bound(t, v0, a0, v_max, a_max, j_max)
        # a random motion within the limits, integrated at 1 ms, compared while |v| <= v_max
        y, v, a = 0.0, v0, a0
        sub = 100
        for k in range(1, N):
            j = rng.uniform(-1, 1) * j_max if rng.random() < 0.5 else j_max
            for _ in range(sub):
                a = min(max(a + j * DT / sub, -a_max), a_max)  # a smaller jerk at the limit
                v_new = v + a * DT / sub
                y += 0.5 * (v + v_new) * DT / sub
                v = v_new
            if abs(v) > v_max:
                break
            assert y <= bound[k] + 1e-9
