"""The lateral path QP (paper eqs. 10-23) in Apollo's piecewise-jerk style, solved with OSQP.

States per sample k = 0..n-1 are `[y, v_y, a_y, j_y]` (eq. 12); the jerk j_k is constant over
[t_k, t_k + T], so the dynamics are the exact integration (PAPER_NOTES.md, eq. 17 corrected):

    y_{k+1} = y_k + v_k T + a_k T^2/2 + j_k T^3/6,  v_{k+1} = v_k + a_k T + j_k T^2/2,
    a_{k+1} = a_k + j_k T.

The cost is the paper's eq. (10) as a time integral, T * sum(p v^2 + q a^2 + r j^2); box
bounds per state and sample (eq. 11) come from the corridor and the vehicle's limits.

Conditioning: a naive formulation (states in SI) has states of very different size (a jerk of
tens of m/s^3 beside a position of metres) and OSQP needs thousands of iterations from a cold
start. The problem is solved in scaled variables z = [y, v tau, a tau^2, j tau^3] / Y, with the
time unit tau (0.3 s) of an emergency manoeuvre's jerk phases, so that all four are of order
one, and the objective is normalised by its largest entry. The matrices and the factorisation
are built once per horizon; each solve only updates the bounds, resets rho (so a result never
depends on earlier solves) and sets the initial iterate from a seed. Termination is at a
moderate tolerance followed by solution polishing (an exact solve on the active set); when
polishing fails (the active set is not identified yet), the solve continues from its iterate
at a tolerance ten times tighter and polishes again, down to a tight one (issue 18: one long
tight-tolerance solve took up to 5485 iterations where polishing succeeds after a few hundred).
The step size rho starts at 1 (the corridors keep many bounds active; measured on the planner
bench it halves the iterations against 0.1) and adapts every 25 iterations (a fixed interval:
a time-based one is not deterministic). `max_iter` bounds the iterations of one whole solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

N_STATES = 4  # y, v_y, a_y, j_y
# A solution may exceed its bounds by this much (physical units) when polishing fails and the
# solve ends at OSQP's tolerance; beyond it the solve counts as failed.
BOUND_TOLERANCE = 1e-3
# The one OSQP outcome accepted (checked by enum, as in `controller.lateral_mpc`): the path must
# hold the corridor's bounds, so "solved inaccurate" counts as a failure here.
SOLVED = osqp.SolverStatus.OSQP_SOLVED
INFINITY = 1e30  # OSQP's infinity (OSQP_INFTY): a bound this large is no bound


@dataclass(frozen=True)
class QPSolution:
    """One solve: the status OSQP reported, the states per sample (physical units) and cost."""

    solved: bool
    status: str
    states: np.ndarray  # (n, 4): y, v_y, a_y, j_y
    objective: float  # eq. (10) in physical units
    iterations: int
    dual: np.ndarray  # scaled dual iterate, to warm-start a later solve


class LateralPathQP:
    """One lateral piecewise-jerk problem of fixed horizon: owns P, q, A and the OSQP solver.

    `n` samples at step `dt`; weights `p`, `q`, `r` on v_y^2, a_y^2, j_y^2 (eq. 10);
    `length_scale` Y and `time_scale` tau set the variable units (see the module docstring).
    """

    def __init__(
        self,
        n: int,
        dt: float,
        p: float,
        q: float,
        r: float,
        length_scale: float = 1.0,
        time_scale: float = 0.3,
        eps: float = 1e-3,
        eps_polish_fallback: float = 1e-6,
        max_iter: int = 4000,
    ) -> None:
        if n < 3 or dt <= 0.0:
            raise ValueError(f"LateralPathQP: need n >= 3 and dt > 0, got n={n}, dt={dt}")
        if min(p, q, r) < 0.0 or max(p, q, r) <= 0.0:
            raise ValueError(f"LateralPathQP: weights must be >= 0, not all 0: {p}, {q}, {r}")
        self.n, self.dt = n, dt
        self.weights = (p, q, r)
        # physical state = unit * scaled state
        self.unit = length_scale / time_scale ** np.arange(N_STATES)
        diag = 2.0 * dt * np.array([0.0, p, q, r]) * self.unit**2
        self.cost_scale = float(diag.max())
        self._p_diag = np.tile(diag / self.cost_scale, n)
        self._p_diag[-1] = 0.0  # the last jerk acts on no interval
        self._n_dyn = 3 * (n - 1)
        if not 0.0 < eps_polish_fallback <= eps or max_iter < 1:
            raise ValueError(
                "LateralPathQP: need 0 < eps_polish_fallback <= eps and max_iter >= 1, got "
                f"{eps_polish_fallback}, {eps}, {max_iter}"
            )
        self._max_iter = max_iter
        # the tolerances polishing is tried at: eps, eps/10, ... down to eps_polish_fallback
        steps = int(np.floor(np.log10(eps / eps_polish_fallback) + 1e-9))
        ladder = [eps / 10.0**k for k in range(steps + 1)]
        if ladder[-1] > eps_polish_fallback * (1.0 + 1e-9):
            ladder.append(eps_polish_fallback)
        self._eps_ladder = tuple(ladder)
        # exact step of the scaled states over one sample (rows y, v, a; columns y, v, a, j)
        h = dt / time_scale
        self._step = np.array(
            [[1.0, h, h * h / 2.0, h**3 / 6.0], [0.0, 1.0, h, h * h / 2.0], [0.0, 0.0, 1.0, h]]
        )
        self._solver = osqp.OSQP()
        self._settings = dict(
            eps_abs=eps,
            eps_rel=eps,
            eps_prim_inf=1e-5,
            eps_dual_inf=1e-5,
            max_iter=max_iter,
            polishing=True,
            polish_refine_iter=5,
            adaptive_rho=True,
            adaptive_rho_interval=25,  # fixed: a time-based interval is not deterministic
            rho=1.0,
            sigma=1e-6,
            scaling=10,
            check_termination=5,
            verbose=False,
        )
        lo, hi = np.full((n, N_STATES), -1.0), np.full((n, N_STATES), 1.0)
        l0, u0 = self.bounds(lo, hi)
        self._solver.setup(self.P(), self.q(), self.A(), l0, u0, **self._settings)
        # The extension's solver and settings, called directly per solve (as the lateral MPC
        # does): the wrapper's `update` clips the bounds to OSQP_INFTY (they are finite) and
        # caches them for derivatives, its `update_settings` walks every setting and its `solve`
        # copies every info field; the calls and so the results are the same.
        self._core = self._solver._solver
        self._core_settings = self._solver.settings

    @property
    def size(self) -> int:
        return N_STATES * self.n

    def P(self) -> sp.csc_matrix:
        """Cost Hessian in scaled variables (diagonal, eq. 23), upper triangle."""
        return sp.diags(self._p_diag, format="csc")

    def q(self) -> np.ndarray:
        """Linear cost term: zero (eq. 23, F = 0)."""
        return np.zeros(self.size)

    def A(self) -> sp.csc_matrix:
        """Constraint matrix: exact dynamics rows (eqs. 18-21, = 0), then identity (bounds)."""
        n, step = self.n, self._step
        rows, cols, vals = [], [], []
        for k in range(n - 1):
            for i in range(3):
                r = 3 * k + i
                for j in range(N_STATES):
                    if step[i, j] != 0.0:
                        rows.append(r)
                        cols.append(N_STATES * k + j)
                        vals.append(step[i, j])
                rows.append(r)
                cols.append(N_STATES * (k + 1) + i)
                vals.append(-1.0)
        size = N_STATES * n
        dyn = sp.csc_matrix((vals, (rows, cols)), shape=(self._n_dyn, size))
        return sp.vstack([dyn, sp.identity(size, format="csc")], format="csc")

    def bounds(self, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """OSQP's l, u from per-sample physical state bounds, shape (n, 4) each (eq. 16)."""
        if lower.shape != (self.n, N_STATES) or upper.shape != (self.n, N_STATES):
            raise ValueError(f"bounds: expected shape {(self.n, N_STATES)}, got {lower.shape}")
        zeros = np.zeros(self._n_dyn)
        lo = np.concatenate([zeros, (lower / self.unit).ravel()])
        hi = np.concatenate([zeros, (upper / self.unit).ravel()])
        return lo, hi

    def objective(self, states: np.ndarray) -> float:
        """Eq. (10) as a time integral, in physical units, for states of shape (n, 4)."""
        p, q, r = self.weights
        v, a, j = states[:, 1], states[:, 2], states[:-1, 3]
        return float(self.dt * (p * v @ v + q * a @ a + r * j @ j))

    def solve(
        self,
        lower: np.ndarray,
        upper: np.ndarray,
        seed: np.ndarray,
        seed_dual: np.ndarray | None = None,
        max_iter: int | None = None,
    ) -> QPSolution:
        """Solve with these bounds from this initial iterate (physical (n, 4) seed), in at most
        `max_iter` iterations (default: the problem's own bound)."""
        if np.any(lower > upper):
            k = int(np.flatnonzero(np.any(lower > upper, axis=1))[0])
            return self._failure(f"bounds cross at sample {k}")
        budget = self._max_iter if max_iter is None else max_iter
        if budget < 1:
            raise ValueError(f"LateralPathQP.solve: max_iter must be >= 1, got {max_iter}")
        lo, hi = self.bounds(lower, upper)
        dual = np.zeros(self._n_dyn + self.size) if seed_dual is None else seed_dual
        solved, status, iterations = self._run((seed / self.unit).ravel(), dual, lo, hi, budget)
        if not solved:
            return self._failure(status, iterations)
        states = self._core.solution.x.reshape(self.n, N_STATES) * self.unit
        violation = float(np.max(np.maximum(lower - states, states - upper)))
        if violation > BOUND_TOLERANCE:
            return self._failure(f"inaccurate (bounds violated by {violation:.1e})", iterations)
        return QPSolution(
            solved=True,
            status=status,
            states=states,
            objective=self.objective(states),
            iterations=iterations,
            dual=np.array(self._core.solution.y),
        )

    def _run(
        self, primal: np.ndarray, dual: np.ndarray, lo: np.ndarray, hi: np.ndarray, budget: int
    ) -> tuple[bool, str, int]:
        """OSQP from this iterate with these constraint bounds, down the tolerance ladder:
        whether it solved, its status and the iterations it took."""
        core, settings = self._core, self._core_settings
        core.update_data_vec(q=None, l=lo, u=hi)
        core.update_rho(self._settings["rho"])
        core.warm_start(primal, dual)
        iterations = 0
        for eps in self._eps_ladder:
            # each step goes on from the last one's iterate (OSQP keeps it), tighter
            settings.eps_abs = settings.eps_rel = eps
            settings.max_iter = budget - iterations
            core.update_settings(settings)
            core.solve()
            info = core.info
            iterations += int(info.iter)
            solved = info.status_val == SOLVED
            if not solved or info.status_polish == 1 or iterations >= budget:
                break
        return solved, str(info.status), iterations

    def _failure(self, status: str, iterations: int = 0) -> QPSolution:
        empty = np.zeros(0)
        return QPSolution(False, status, np.zeros((0, N_STATES)), np.inf, iterations, empty)


class SoftLateralPathQP(LateralPathQP):
    """The same problem with soft position bounds: per sample a slack s_k >= 0 lets y leave
    [y_min, y_max] by s_k at the cost `penalty` * (s_k + s_k^2) (per metre and sample, in the
    units of eq. 10), so that a path exists from any start and, where the hard problem is
    feasible, the exact (linear) penalty leaves its bounds as they are once it exceeds the
    bounds' multipliers. The other bounds (speed, acceleration, jerk, the start) stay hard.

    Variables: the n samples' scaled states, then the n slacks (m); constraints: the dynamics,
    every state's box (y's open but at the start), y_k + s_k >= y_min, y_k - s_k <= y_max and
    s_k >= 0."""

    def __init__(self, *args: float, penalty: float = 1e3, **kwargs: float) -> None:
        self.penalty = penalty  # read by P and q, which the base set-up calls
        super().__init__(*args, **kwargs)

    @property
    def size(self) -> int:
        return (N_STATES + 1) * self.n

    def P(self) -> sp.csc_matrix:
        slack = np.full(self.n, 2.0 * self.penalty / self.cost_scale)
        return sp.diags(np.concatenate([self._p_diag, slack]), format="csc")

    def q(self) -> np.ndarray:
        return np.concatenate([np.zeros(N_STATES * self.n), np.full(self.n, self.penalty)]) / (
            self.cost_scale
        )

    def A(self) -> sp.csc_matrix:
        n = self.n
        hard = super().A()  # dynamics, then the states' box
        pick_y = sp.csc_matrix(
            (np.ones(n), (np.arange(n), N_STATES * np.arange(n))), shape=(n, N_STATES * n)
        )
        eye = sp.identity(n, format="csc")
        zero = sp.csc_matrix((hard.shape[0], n))
        return sp.vstack(
            [
                sp.hstack([hard, zero]),
                sp.hstack([pick_y, eye]),  # y + s >= y_min
                sp.hstack([pick_y, -eye]),  # y - s <= y_max
                sp.hstack([sp.csc_matrix((n, N_STATES * n)), eye]),  # s >= 0
            ],
            format="csc",
        )

    def bounds(self, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lo_hard, hi_hard = super().bounds(lower, upper)
        y_rows = self._n_dyn + N_STATES * np.arange(1, self.n)
        lo_hard[y_rows], hi_hard[y_rows] = -INFINITY, INFINITY  # y's bounds are the soft rows
        inf = np.full(self.n, INFINITY)
        y_lo, y_hi = lower[:, 0] / self.unit[0], upper[:, 0] / self.unit[0]
        lo = np.concatenate([lo_hard, y_lo, -inf, np.zeros(self.n)])
        hi = np.concatenate([hi_hard, inf, y_hi, inf])
        return lo, hi

    def solve(
        self,
        lower: np.ndarray,
        upper: np.ndarray,
        seed: np.ndarray,
        seed_dual: np.ndarray | None = None,
        max_iter: int | None = None,
    ) -> QPSolution:
        """As `LateralPathQP.solve` (a dual seed of another problem is not used); the status
        gives the largest slack taken, the dual is the part the hard problem has."""
        if np.any(lower[:, 1:] > upper[:, 1:]):
            k = int(np.flatnonzero(np.any(lower[:, 1:] > upper[:, 1:], axis=1))[0])
            return self._failure(f"bounds cross at sample {k}")
        budget = self._max_iter if max_iter is None else max_iter
        lo, hi = self.bounds(lower, upper)
        slack0 = np.maximum(np.maximum(lower[:, 0] - seed[:, 0], seed[:, 0] - upper[:, 0]), 0.0)
        primal = np.concatenate([(seed / self.unit).ravel(), slack0])
        dual = np.zeros(lo.size)
        solved, status, iterations = self._run(primal, dual, lo, hi, budget)
        if not solved:
            return self._failure(status, iterations)
        x = np.array(self._core.solution.x)
        states = x[: N_STATES * self.n].reshape(self.n, N_STATES) * self.unit
        slack = np.maximum(x[N_STATES * self.n :], 0.0)
        hard = np.maximum(lower[:, 1:] - states[:, 1:], states[:, 1:] - upper[:, 1:])
        soft = np.maximum(lower[:, 0] - states[:, 0], states[:, 0] - upper[:, 0]) - slack
        violation = float(max(np.max(hard), np.max(soft)))
        if violation > BOUND_TOLERANCE:
            return self._failure(f"inaccurate (bounds violated by {violation:.1e})", iterations)
        return QPSolution(
            solved=True,
            status=f"{status}, position bounds left by up to {float(np.max(slack)):.3f} m",
            states=states,
            objective=self.objective(states),
            iterations=iterations,
            # laid out as the hard problem's (dynamics, box), to warm-start that one
            dual=np.array(self._core.solution.y[: self._n_dyn + N_STATES * self.n]),
        )


def reach_bound(
    t: np.ndarray, v0: float, a0: float, v_max: float, a_max: float, j_max: float
) -> np.ndarray:
    """An upper bound on the displacement reachable at the sample times t (from y = 0, t[0] = 0).

    Any path within the limits has a(t) <= min(a0 + j_max t, a_max), so its speed is at most
    the integral of that, and at most v_max; the displacement is at most the integral of the
    smaller of the two (here an upper Riemann sum on a grid 1/50 of the sample step). Used to
    refuse a corridor that no path can follow before asking the solver.
    """
    steps = 50
    dt = float(t[1] - t[0]) / steps
    tf = np.arange((len(t) - 1) * steps + 1) * dt
    ta = np.minimum(tf, max(a_max - a0, 0.0) / j_max)
    v = v0 + a0 * ta + 0.5 * j_max * ta**2 + a_max * (tf - ta)
    v = np.minimum(v, v_max)
    y = np.concatenate([[0.0], np.cumsum(np.maximum(v[1:], v[:-1]) * dt)])
    return y[::steps]


def lane_change_shape(sigma: np.ndarray) -> np.ndarray:
    """The normalised jerk-limited move (0 -> 1 over sigma in [0, 1]) of `lane_change_profile`."""
    u = np.clip(sigma, 0.0, 1.0)
    w = np.minimum(u, 1.0 - u)  # the move is point-symmetric about its middle
    first = 16.0 * w**3 / 3.0
    r = w - 0.25
    second = 1.0 / 12.0 + r + 4.0 * r * r - 16.0 * r**3 / 3.0
    half = np.where(w <= 0.25, first, second)
    return np.where(u <= 0.5, half, 1.0 - half)


def lane_change_profile(
    t: np.ndarray, t_start: float, duration: float, y_from: float, y_to: float
) -> np.ndarray:
    """A jerk-limited move from y_from to y_to: four equal constant-jerk phases (+J, -J, -J, +J).

    Lateral acceleration rises and falls linearly (peak 8*dy/D^2), the speed peaks at 2*dy/D,
    J = 32*dy/D^3; before t_start the state rests at y_from, after t_start + D at y_to.
    Returns (len(t), 4) states [y, v, a, j], used to seed the QP.
    """
    dy = y_to - y_from
    sigma = np.clip((np.asarray(t, dtype=float) - t_start) / duration, 0.0, 1.0)
    inside = (sigma > 0.0) & (sigma < 1.0)
    w = np.minimum(sigma, 1.0 - sigma)
    # speed and acceleration of the normalised move, then scaled by dy and the duration
    r = w - 0.25
    speed = np.where(w <= 0.25, 16.0 * w * w, 1.0 + 8.0 * r - 16.0 * r * r)
    accel = np.where(w <= 0.25, 32.0 * w, 8.0 - 32.0 * r) * np.where(sigma <= 0.5, 1.0, -1.0)
    jerk = np.where((sigma % 0.75) < 0.25, 32.0, -32.0)
    out = np.empty((len(sigma), N_STATES))
    out[:, 0] = y_from + dy * lane_change_shape(sigma)
    out[:, 1] = np.where(inside, dy * speed / duration, 0.0)
    out[:, 2] = np.where(inside, dy * accel / duration**2, 0.0)
    out[:, 3] = np.where(inside, dy * jerk / duration**3, 0.0)
    return out
