"""Lateral path tracking: linear MPC on a dynamic bicycle model in path-error coordinates (OSQP).

State x = (e1, e1', e2, e2', delta): lateral error of the centre of gravity and its rate, the
yaw's error from the path tangent and its rate, and the road-wheel angle, which follows the
command u through the steering actuator's first-order lag (the lag is compensated because the
MPC predicts it). The path's yaw rate v*kappa enters as a measured disturbance previewed along
the horizon; the reference of u is the steady-state cornering steer for that curvature
(curvature feedforward). The reference of e2 is zero (the yaw along the path, which keeps the
heading error small at the cost of some lateral error while cornering), or a share
`heading_slip_share` of the model's steady-state side slip (1: the centre of gravity exactly on
the path in steady cornering).
The continuous model is discretised by zero-order hold at the prediction step (the matrix
exponential of the augmented system, `scipy.linalg.expm`); the terminal cost is the discrete
Riccati matrix of the LQR (`scipy.linalg.solve_discrete_are`). Both are the calls python-control's
`c2d(method="zoh")` and `dlqr` make, done here directly so that the controller does not import
python-control (over a second of every run's start); a test checks they agree bit for bit.

Braking (issue 14): with `braking_model`, while the plan brakes (`Plan.ax`), the prediction is
linear time-varying along the planned slowing: step k's model is at the speed of the step's
middle on a constant deceleration (the larger of the measured one, which the load transfer
follows, and the plan's mean over the horizon), its axle cornering
stiffnesses scaled by the axle loads under the longitudinal load transfer m a h / L (h the
centre of gravity's height the MPC assumes, `cg_height`), and e1'' carries the speed's own change
(-a e2). These models are cached per (speed band, deceleration band) as the constant-speed ones.

Speed scheduling: the models (and their terminal costs) are computed for a grid of speed bands,
each on its first use (a module-level cache keeps them per configuration, so later controllers
of the same configuration find them ready); one OSQP problem is set up once and, when the speed
enters another band, only its matrix values are updated (same sparsity), so there is never a new
setup in the loop. Each solve is warm-started from the previous solution shifted by one
controller period, and OSQP tests convergence every `check_termination` iterations: its default
of 25 would make every warm-started solve run 25 iterations where 5 to 15 reach the tolerances.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp
from scipy import linalg

from common.constants import G
from controller.path_frame import PathFrame
from controller.types import EgoState, LateralOutput, Plan
from controller.vehicle import VehicleConfig

NX = 5  # e1, e1', e2, e2', delta
# The speed whose band the one OSQP setup is made with (any band would do: entering another band
# only updates the Hessian's values); the paper's scenarios start at 25 m/s.
SETUP_SPEED = 25.0  # m/s
# OSQP outcomes whose first command is used (checked by enum). "Solved inaccurate" (tolerances
# met only at OSQP's relaxed level) is kept: one command of it, clamped to the rate and angle
# limits and re-solved next cycle, is closer to optimal than the fallback LQR law, which knows
# neither the preview nor the limits. The planner (`controller.path_qp`) accepts only
# OSQP_SOLVED, as its whole path must hold the corridor's bounds.
ACCEPTED = frozenset({osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE})


@dataclass(frozen=True)
class LateralMpcConfig:
    dt: float = 0.01  # controller period, s
    model_dt: float = 0.02  # prediction step, s
    horizon: int = 40  # prediction steps
    q_lateral: float = 300.0  # weight on e1, 1/m^2
    q_lateral_rate: float = 5.0  # weight on e1', s^2/m^2
    q_heading: float = 30000.0  # weight on e2, 1/rad^2
    q_heading_rate: float = 50.0  # weight on e2', s^2/rad^2
    r_steer: float = 100.0  # weight on the road-wheel command's deviation from feedforward
    r_steer_step: float = 3000.0  # weight on the command's change per prediction step
    heading_slip_share: float = 0.0  # share of the model's steady side slip in the e2 reference
    rate_margin: float = 0.9  # share of the steering rate limit the MPC may use
    angle_margin: float = 0.95  # share of the road-wheel angle limit the MPC may use
    friction_slip_share: float = 0.0  # > 0: the front slip angle is held within this share of
    # the linear model's front slip at mu*g, m mu g lr / (L cf) (the `limit` profile; 0: off)
    speed_min: float = 2.0  # below this the model of speed_min is used, m/s
    speed_max: float = 45.0  # m/s
    speed_band: float = 0.5  # width of a speed band of the schedule, m/s
    braking_model: bool = False  # a braking plan: the LTV model along its slowing (issue 14)
    cg_height: float = 0.0  # m, centre of gravity height of the load transfer (0: none)
    decel_band: float = 0.5  # m/s^2, width of a deceleration band of the braking model
    decel_max: float = 10.0  # m/s^2, the braking model's largest deceleration
    max_iter: int = 200  # OSQP iterations per solve
    check_termination: int = 5  # OSQP tests convergence every this many iterations
    eps_abs: float = 1e-5
    eps_rel: float = 1e-5

    def __post_init__(self) -> None:
        for name, (low, low_open, high) in _LIMITS.items():
            value = getattr(self, name)
            below = value <= low if low_open else value < low
            if not math.isfinite(value) or below or value > high:
                bound = f"{'>' if low_open else '>='} {low}" + (
                    f" and <= {high}" if high < math.inf else ""
                )
                raise ValueError(f"LateralMpcConfig.{name}: must be {bound}, got {value!r}")
        if not self.speed_max > self.speed_min:
            raise ValueError("LateralMpcConfig.speed_max: must be above speed_min")


# field: (lower bound, lower bound excluded, upper bound)
_LIMITS = {
    "dt": (0.0, True, math.inf),
    "model_dt": (0.0, True, math.inf),
    "horizon": (2, False, math.inf),
    "q_lateral": (0.0, False, math.inf),
    "q_lateral_rate": (0.0, False, math.inf),
    "q_heading": (0.0, False, math.inf),
    "q_heading_rate": (0.0, False, math.inf),
    "r_steer": (0.0, True, math.inf),
    "r_steer_step": (0.0, False, math.inf),
    "heading_slip_share": (0.0, False, 1.0),
    "rate_margin": (0.0, True, 1.0),
    "angle_margin": (0.0, True, 1.0),
    "friction_slip_share": (0.0, False, math.inf),
    "speed_min": (0.0, True, math.inf),
    "speed_max": (0.0, True, math.inf),
    "speed_band": (0.0, True, math.inf),
    "cg_height": (0.0, False, math.inf),
    "decel_band": (0.0, True, math.inf),
    "decel_max": (0.0, False, math.inf),
    "max_iter": (1, False, math.inf),
    "check_termination": (1, False, math.inf),
    "eps_abs": (0.0, True, math.inf),
    "eps_rel": (0.0, True, math.inf),
}


@dataclass(frozen=True)
class _BandModel:
    """One speed band: the condensed QP's Hessian and linear-term maps, fallback and references.

    Over the horizon the predicted states are X = Phi x0 + Gamma u + Psi d (d the path yaw rate
    per step), so the QP in the commands u alone has the Hessian `hessian` and the linear term
    q = gx @ x0 + gd @ d + gu * u_prev.
    """

    speed: float
    hessian: np.ndarray  # (N, N)
    gx: np.ndarray  # (N, 5)
    gd: np.ndarray  # (N, N + 1)
    # the fallback law's (5,) dlqr gain, or the (Ad, Bd, Q, R) it is solved from on first use
    fallback: np.ndarray | tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    x_ss: np.ndarray  # (5,) steady-state state per unit of path yaw rate
    u_ss: float  # steady-state road-wheel command per unit of path yaw rate

    def __post_init__(self) -> None:
        for value in (self.hessian, self.gx, self.gd, self.x_ss):
            value.setflags(write=False)  # shared between controllers through the cache

    @functools.cached_property
    def gain(self) -> np.ndarray:
        """(5,) dlqr gain of the fallback law u = u_ref - gain (x - x_ref). A braking band's is
        a Riccati solve of its own (a quarter of building the band), made on the first failed
        solve that needs it: the same call on the same matrices, so the same gain."""
        if isinstance(self.fallback, np.ndarray):
            gain = self.fallback
        else:
            gain = np.asarray(dlqr(*self.fallback)[0])[0]
        gain.setflags(write=False)
        return gain


@dataclass(frozen=True)
class ErrorModel:
    """A continuous linear model x' = A x + B (u, v*kappa), the state fully measured."""

    A: np.ndarray  # (5, 5)
    B: np.ndarray  # (5, 2)


def zoh(model: ErrorModel, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of the zero-order-hold discretisation, computed as scipy.signal.cont2discrete
    (which python-control's c2d calls) computes it: expm of the augmented matrix."""
    a, b = model.A, model.B
    n, m = b.shape
    em = np.vstack((np.hstack((a, b)), np.hstack((np.zeros((m, n)), np.zeros((m, m))))))
    ms = linalg.expm(dt * em)[:n, :]
    return np.array(ms[:, :n], dtype=float), np.array(ms[:, n:], dtype=float)


def dlqr(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, ...]:
    """(gain K, Riccati solution X) of the discrete LQR, as python-control's dlqr computes them
    without slycot (a zero cross weight, then K = (B'XB + R)^-1 (B'XA + S'))."""
    a, b = np.array(a, ndmin=2, dtype=float), np.array(b, ndmin=2, dtype=float)
    q, r = np.array(q, ndmin=2, dtype=float), np.array(r, ndmin=2, dtype=float)
    cross = np.zeros((q.shape[0], r.shape[1]))
    x = linalg.solve_discrete_are(a, b, q, r, e=None, s=cross)
    gain = linalg.solve(b.T @ x @ b + r, b.T @ x @ a + cross.T)
    return gain, x


def error_dynamics(vehicle: VehicleConfig, speed: float) -> ErrorModel:
    """Continuous path-error bicycle model at a speed: inputs (u, v*kappa), outputs the state."""
    return _error_dynamics(vehicle, vehicle.cf, vehicle.cr, speed)


def _error_dynamics(vehicle: VehicleConfig, cf: float, cr: float, v: float) -> ErrorModel:
    """`error_dynamics` with the axles' cornering stiffnesses `cf`, `cr` in place of the
    vehicle's (a braking model's are scaled by the load transfer)."""
    m, iz, lf, lr, tau = vehicle.mass, vehicle.iz, vehicle.lf, vehicle.lr, vehicle.steering_lag
    a = np.zeros((NX, NX))
    a[0, 1] = 1.0
    a[1, 1] = -(cf + cr) / (m * v)
    a[1, 2] = (cf + cr) / m
    a[1, 3] = (cr * lr - cf * lf) / (m * v)
    a[1, 4] = cf / m
    a[2, 3] = 1.0
    a[3, 1] = (cr * lr - cf * lf) / (iz * v)
    a[3, 2] = (cf * lf - cr * lr) / iz
    a[3, 3] = -(cf * lf**2 + cr * lr**2) / (iz * v)
    a[3, 4] = cf * lf / iz
    a[4, 4] = -1.0 / tau
    b = np.zeros((NX, 2))
    b[4, 0] = 1.0 / tau
    b[1, 1] = (cr * lr - cf * lf) / (m * v) - v
    b[3, 1] = -(cf * lf**2 + cr * lr**2) / (iz * v)
    return ErrorModel(a, b)


def _steady_states(models: list[ErrorModel]) -> tuple[np.ndarray, np.ndarray]:
    """`_steady_state` of each model, (K, 5) states and (K,) commands: the K 2x2 systems in one
    stacked `np.linalg.solve` (the same LAPACK solve per system)."""
    a = np.array([m.A for m in models])
    b = np.array([m.B for m in models])
    m2 = np.stack((a[:, [1, 3], 2], a[:, [1, 3], 4]), axis=-1)
    rhs = -b[:, [1, 3], 1]
    solved = np.linalg.solve(m2, rhs[:, :, None])[:, :, 0]
    x = np.zeros((len(models), NX))
    x[:, 2] = solved[:, 0]
    x[:, 4] = solved[:, 1]
    return x, solved[:, 1].copy()


def _steady_state(sys: ErrorModel) -> tuple[np.ndarray, float]:
    """Steady cornering per unit path yaw rate: e1 = e1' = e2' = 0, solve for e2, delta = u."""
    a, b = np.asarray(sys.A), np.asarray(sys.B)
    # rows 1 and 3 (e1'' and e2'') with unknowns e2 and delta (= u)
    m = np.array([[a[1, 2], a[1, 4]], [a[3, 2], a[3, 4]]])
    rhs = -np.array([b[1, 1], b[3, 1]])
    e2, delta = np.linalg.solve(m, rhs)
    x = np.zeros(NX)
    x[2] = e2
    x[4] = delta
    return x, float(delta)


def band_count(cfg: LateralMpcConfig) -> int:
    """Number of bands of the speed schedule (band i is at speed_min + i * speed_band)."""
    return int(math.floor((cfg.speed_max - cfg.speed_min) / cfg.speed_band)) + 1


@functools.lru_cache(maxsize=1024)
def band_model(cfg: LateralMpcConfig, vehicle: VehicleConfig, index: int) -> _BandModel:
    """Band `index` of the speed schedule, computed on first use and cached per (config,
    vehicle, index), read-only: a controller builds only the bands its runs reach."""
    if not 0 <= index < band_count(cfg):
        raise ValueError(f"speed band {index} outside 0..{band_count(cfg) - 1}")
    return _band_model(cfg, vehicle, cfg.speed_min + cfg.speed_band * index)


def _state_weights(cfg: LateralMpcConfig) -> np.ndarray:
    return np.diag([cfg.q_lateral, cfg.q_lateral_rate, cfg.q_heading, cfg.q_heading_rate, 0.0])


def _band_model(cfg: LateralMpcConfig, vehicle: VehicleConfig, speed: float) -> _BandModel:
    n = cfg.horizon
    q = _state_weights(cfg)
    sys_c = error_dynamics(vehicle, speed)
    ad, b_d = zoh(sys_c, cfg.model_dt)
    bd = b_d[:, 0]
    ed = b_d[:, 1]
    gain, terminal = dlqr(ad, bd[:, None], q, np.array([[cfg.r_steer]]))
    x_ss, u_ss = _steady_state(sys_c)
    x_ss[2] *= cfg.heading_slip_share

    # impulse responses A^k B and A^k E, k = 0..N-1, and the free responses A^k, k = 1..N
    pulse_u = np.empty((n, NX))
    pulse_d = np.empty((n, NX))
    phi = np.empty((n, NX, NX))
    pulse_u[0], pulse_d[0], power = bd, ed, ad
    for k in range(1, n):
        pulse_u[k] = ad @ pulse_u[k - 1]
        pulse_d[k] = ad @ pulse_d[k - 1]
        phi[k - 1] = power
        power = ad @ power
    phi[n - 1] = power
    # Gamma[k, :, j] = A^(k-j) B for j <= k (row block k predicts x_{k+1}); Psi likewise
    lag = np.arange(n)[:, None] - np.arange(n)[None, :]
    causal = (lag >= 0)[:, :, None]
    gamma = np.where(causal, pulse_u[np.clip(lag, 0, None)], 0.0).transpose(0, 2, 1)
    psi = np.where(causal, pulse_d[np.clip(lag, 0, None)], 0.0).transpose(0, 2, 1)
    weights = np.broadcast_to(q, (n, NX, NX)).copy()
    weights[-1] = terminal
    gq = np.einsum("kij,kil->jkl", gamma, weights)  # (Gamma^T Qbar) as (j, k, l)
    diff = np.eye(n) - np.eye(n, k=-1)
    hessian = np.einsum("jkl,kli->ji", gq, gamma)
    hessian = 2.0 * (hessian + cfg.r_steer * np.eye(n) + cfg.r_steer_step * diff.T @ diff)
    # the stage references X_ref[k] = x_ss d_{k+1}, u_ref[k] = u_ss d_k over d_0..d_N
    gd = np.zeros((n, n + 1))
    gd[:, :n] = 2.0 * np.einsum("jkl,kli->ji", gq, psi) - 2.0 * cfg.r_steer * u_ss * np.eye(n)
    gd[:, 1:] -= 2.0 * np.einsum("jkl,l->jk", gq, x_ss)
    gx = 2.0 * np.einsum("jkl,kli->ji", gq, phi)
    return _BandModel(
        speed=speed,
        hessian=0.5 * (hessian + hessian.T),
        gx=gx,
        gd=gd,
        fallback=np.asarray(gain)[0],
        x_ss=x_ss,
        u_ss=u_ss,
    )


def braking_dynamics(
    vehicle: VehicleConfig, speed: float, decel: float, cg_height: float
) -> ErrorModel:
    """`error_dynamics` at `speed` while decelerating at `decel` (m/s^2, >= 0): each axle's
    cornering stiffness scaled by its load under the transfer m decel h / L (front
    1 + decel h / (g lr), rear 1 - decel h / (g lf)), and e1'' = ... - decel e2 (the speed's
    own change in e1' = vy + v e2)."""
    transfer = decel * cg_height / G
    if not transfer < vehicle.lf:
        raise ValueError(
            f"braking_dynamics: decel {decel} m/s^2 at cg_height {cg_height} m unloads the rear"
        )
    cf = vehicle.cf * (1.0 + transfer / vehicle.lr)
    cr = vehicle.cr * (1.0 - transfer / vehicle.lf)
    model = _error_dynamics(vehicle, cf, cr, speed)
    model.A[1, 2] -= decel
    return model


def braking_prediction(
    cfg: LateralMpcConfig, vehicle: VehicleConfig, speed: float, decel: float
) -> tuple[list[ErrorModel], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The LTV prediction over the horizon from `speed` at a constant `decel`: the step models
    (each at its middle's speed, zero-order hold) and Phi (N, 5, 5), Gamma (N, 5, N),
    Psi (N, 5, N) with X[k] = Phi[k] x0 + Gamma[k] u + Psi[k] d predicting x_{k+1}, and each
    step's [Ad | Bd] (N, 5, 7)."""
    n, dt = cfg.horizon, cfg.model_dt
    models = [
        braking_dynamics(
            vehicle, max(speed - decel * (k + 0.5) * dt, cfg.speed_min), decel, cfg.cg_height
        )
        for k in range(n)
    ]
    # the zero-order hold of every step as `zoh` does it, in one call of expm on the stack
    em = np.zeros((n, NX + 2, NX + 2))
    em[:, :NX, :NX] = [m.A for m in models]
    em[:, :NX, NX:] = [m.B for m in models]
    ms = linalg.expm(dt * em)[:, :NX, :]
    phi = np.empty((n, NX, NX))
    gamma = np.zeros((n, NX, n))
    psi = np.zeros((n, NX, n))
    power = np.eye(NX)
    for k in range(n):
        ad, b_d = ms[k, :, :NX], ms[k, :, NX:]
        if k:
            gamma[k] = ad @ gamma[k - 1]
            psi[k] = ad @ psi[k - 1]
        gamma[k][:, k] = b_d[:, 0]
        psi[k][:, k] = b_d[:, 1]
        power = ad @ power
        phi[k] = power
    return models, phi, gamma, psi, ms


@functools.lru_cache(maxsize=4096)
def braking_band_model(
    cfg: LateralMpcConfig, vehicle: VehicleConfig, index: int, decel_index: int
) -> _BandModel:
    """Speed band `index` decelerating at `decel_index` deceleration bands: the LTV model's
    condensed QP, cached like `band_model`."""
    if not 0 <= index < band_count(cfg):
        raise ValueError(f"speed band {index} outside 0..{band_count(cfg) - 1}")
    speed = cfg.speed_min + cfg.speed_band * index
    decel = cfg.decel_band * decel_index
    n = cfg.horizon
    q = _state_weights(cfg)
    models, phi, gamma, psi, held = braking_prediction(cfg, vehicle, speed, decel)
    x_ss, u_ss = _steady_states(models)
    x_ss[:, 2] *= cfg.heading_slip_share
    r = np.array([[cfg.r_steer]])
    _, terminal = dlqr(held[-1, :, :NX], held[-1, :, NX : NX + 1], q, r)
    weights = np.broadcast_to(q, (n, NX, NX)).copy()
    weights[-1] = terminal
    gq = np.einsum("kij,kil->jkl", gamma, weights)
    diff = np.eye(n) - np.eye(n, k=-1)
    hessian = np.einsum("jkl,kli->ji", gq, gamma)
    hessian = 2.0 * (hessian + cfg.r_steer * np.eye(n) + cfg.r_steer_step * diff.T @ diff)
    # X_ref[k] = x_ss[k] d_{k+1} (step k's steady state), u_ref[k] = u_ss[k] d_k
    gd = np.zeros((n, n + 1))
    gd[:, :n] = 2.0 * np.einsum("jkl,kli->ji", gq, psi) - 2.0 * cfg.r_steer * np.diag(u_ss)
    gd[:, 1:] -= 2.0 * np.einsum("jkl,kl->jk", gq, x_ss)
    gx = 2.0 * np.einsum("jkl,kli->ji", gq, phi)
    return _BandModel(
        speed=speed,
        hessian=0.5 * (hessian + hessian.T),
        gx=gx,
        gd=gd,
        fallback=(held[0, :, :NX].copy(), held[0, :, NX : NX + 1].copy(), q, r),
        x_ss=x_ss[0].copy(),
        u_ss=float(u_ss[0]),
    )


class LateralMpc:
    """Follows a Plan with the front road-wheel angle; outputs the steering-wheel angle command."""

    def __init__(self, config: LateralMpcConfig, vehicle: VehicleConfig) -> None:
        self.config = config
        self.vehicle = vehicle
        self._n = config.horizon
        self._rate_step = config.rate_margin * vehicle.steering_rate_limit * config.model_dt
        self._rate_cycle = config.rate_margin * vehicle.steering_rate_limit * config.dt
        self._angle_max = config.angle_margin * vehicle.max_road_wheel_angle
        self._bands: list[_BandModel | None] = [None] * band_count(config)
        self._braking_bands: dict[tuple[int, int], _BandModel] = {}
        self._triu = _upper_triangle_csc(self._n)
        # per-cycle constants, made once: the horizon's sample indices (as floats, exactly) and
        # the warm start's shift weights, each the value the cycle used to compute in place
        self._samples = np.arange(self._n + 1, dtype=float)
        self._offsets = config.model_dt * np.arange(self._n + 1)
        frac = config.dt / config.model_dt
        self._shift = (1.0 - frac, frac)
        self._u_next = np.empty(self._n)
        self.reset()

    def reset(self) -> None:
        """Forgets the previous command, the solver's state and the plan (a new manoeuvre).

        The one OSQP setup happens here (construction calls it), never in `step`.
        """
        self._setup()
        self._u_prev: float | None = None  # the first step starts from the measured angle
        self._frame: PathFrame | None = None
        self._plan: Plan | None = None
        self._plan_speed = np.zeros(0)
        self._plan_brakes = False
        self._warm: np.ndarray | None = None
        self.failures = 0
        self.last_status = ""

    def _band_index(self, speed: float) -> int:
        cfg = self.config
        i = round((min(max(speed, cfg.speed_min), cfg.speed_max) - cfg.speed_min) / cfg.speed_band)
        return min(int(i), len(self._bands) - 1)

    def _decel_index(self, decel: float) -> int:
        cfg = self.config
        return int(round(min(max(decel, 0.0), cfg.decel_max) / cfg.decel_band))

    def _band_model(self, key: tuple[int, int]) -> _BandModel:
        """The band's model (speed band, deceleration band), from the module cache on this
        controller's first use of it."""
        index, decel_index = key
        if decel_index:
            model = self._braking_bands.get(key)
            if model is None:
                model = braking_band_model(self.config, self.vehicle, index, decel_index)
                self._braking_bands[key] = model
            return model
        model = self._bands[index]
        if model is None:
            model = self._bands[index] = band_model(self.config, self.vehicle, index)
        return model

    # ---- the QP in u: box on the angle, bounds on the step between commands ----------------
    def _setup(self) -> None:
        n = self._n
        self._band = (self._band_index(SETUP_SPEED), 0)
        rows, cols, indptr = self._triu
        h = self._band_model(self._band).hessian
        hessian = sp.csc_matrix((h[rows, cols], rows, indptr), shape=(n, n))
        diff = np.eye(n) - np.eye(n, k=-1)
        a = sp.csc_matrix(np.vstack([np.eye(n), diff]))
        self._l = np.concatenate([np.full(n, -self._angle_max), np.full(n, -self._rate_step)])
        self._u = np.concatenate([np.full(n, self._angle_max), np.full(n, self._rate_step)])
        self._solver = osqp.OSQP()
        self._solver.setup(
            hessian,
            np.zeros(n),
            a,
            self._l,
            self._u,
            verbose=False,
            warm_starting=True,
            polishing=False,
            max_iter=self.config.max_iter,
            eps_abs=self.config.eps_abs,
            eps_rel=self.config.eps_rel,
            check_termination=self.config.check_termination,
        )
        # The extension's solver, called directly each cycle: the wrapper's `update`, which
        # clips the vectors to OSQP_INFTY (these are finite and small) and caches them for
        # derivatives, and its `solve`, which copies every info field into a new namespace,
        # cost as much as the solve itself; the calls and so the results are the same.
        self._core = self._solver._solver

    def _load_band(self, key: tuple[int, int]) -> None:
        rows, cols, _ = self._triu
        self._solver.update(Px=self._band_model(key).hessian[rows, cols])
        self._band = key

    # ---- one cycle --------------------------------------------------------------------------
    def step(self, ego: EgoState, plan: Plan, mu: float | None = None) -> LateralOutput:
        """One control cycle: errors against the plan, one QP solve, the steering-wheel command.

        `mu` is the road's estimated friction; with `friction_slip_share` it bounds the angle
        (`_friction_box`), so that the front tires are not asked beyond their peak at the limit."""
        cfg, n = self.config, self._n
        if plan is not self._plan:
            self._frame = PathFrame(plan)
            self._plan_speed = np.gradient(plan.x, plan.t)  # along the road, once per plan
            self._plan_brakes = plan.ax is not None and bool(np.any(plan.ax))
            self._plan = plan
        frame = self._frame
        assert frame is not None
        point = frame.project(ego.x, ego.y)
        e2 = _wrap(ego.yaw - point.heading)
        vx = ego.vx
        speed = min(max(vx, cfg.speed_min), cfg.speed_max)
        braking = self._plan_brakes  # an evasion that brakes
        if braking:
            slowing = _planned_slowing(plan, self._plan_speed, ego.t + self._offsets)
        key = (self._band_index(vx), 0)
        if braking and cfg.braking_model:
            # the load transfer follows the deceleration reached, the plan's the one to come
            decel = max(-ego.ax, speed * (1.0 - float(slowing[-1])) / (n * cfg.model_dt))
            key = (key[0], self._decel_index(decel))
        if key != self._band:
            self._load_band(key)
        band = self._band_model(key)
        low, high = -self._angle_max, self._angle_max
        if cfg.friction_slip_share > 0.0 and mu is not None:
            low, high = self._friction_box(ego, speed, mu)
            self._l[:n], self._u[:n] = low, high

        s_dot = max(vx, 0.0) * math.cos(e2) - ego.vy * math.sin(e2)
        x0 = np.array(
            [
                point.lateral_error,
                ego.vy * math.cos(e2) + vx * math.sin(e2),
                e2,
                ego.yaw_rate - s_dot * point.curvature,
                ego.road_wheel_angle,
            ]
        )
        if braking:  # issue 14
            v_pred = speed * slowing
            steps = 0.5 * (v_pred[1:] + v_pred[:-1]) * cfg.model_dt
            s_pred = point.s + np.concatenate(([0.0], np.cumsum(steps)))
            d = v_pred * frame.curvature(s_pred)
        else:
            s_pred = point.s + speed * cfg.model_dt * self._samples
            d = speed * frame.curvature(s_pred)  # path yaw rate over the horizon
        # einsum, not BLAS: a multi-threaded BLAS waking its threads for products this small
        # costs more than the products, and far more on a loaded machine
        q = np.einsum("ij,j->i", band.gx, x0) + np.einsum("ij,j->i", band.gd, d)
        u_prev = ego.road_wheel_angle if self._u_prev is None else self._u_prev
        q[0] -= 2.0 * cfg.r_steer_step * u_prev
        self._l[n] = u_prev - self._rate_cycle
        self._u[n] = u_prev + self._rate_cycle
        core = self._core
        core.update_data_vec(q=q, l=self._l, u=self._u)
        if self._warm is not None:
            core.warm_start(self._warm, None)
        core.solve()
        info = core.info
        self.last_status = info.status
        if info.status_val in ACCEPTED:
            x = core.solution.x
            command = float(x[0])
            self._warm = self._shifted(x)
        else:
            self.failures += 1
            command = band.u_ss * d[0] - float(band.gain @ (x0 - band.x_ss * d[0]))
            self._warm = None
        command = min(max(command, u_prev - self._rate_cycle), u_prev + self._rate_cycle)
        command = min(max(command, low), high)
        self._u_prev = command
        return LateralOutput(
            steering_wheel_angle=command * self.vehicle.steering_ratio,
            lateral_error=point.lateral_error,
            heading_error=e2,
        )

    def _friction_box(self, ego: EgoState, speed: float, mu: float) -> tuple[float, float]:
        """The road-wheel angles whose front slip angle stays within `friction_slip_share` of the
        linear model's front slip at mu*g: about the front axle's direction of travel, so that
        the MPC may still counter-steer a sliding car; within the actuator's own bound."""
        veh = self.vehicle
        slip = self.config.friction_slip_share * veh.mass * mu * G * veh.lr
        slip /= veh.wheelbase * veh.cf
        travel = math.atan2(ego.vy + veh.lf * ego.yaw_rate, speed)
        low = min(max(travel - slip, -self._angle_max), self._angle_max)
        high = min(max(travel + slip, -self._angle_max), self._angle_max)
        return low, high

    def _shifted(self, u: np.ndarray) -> np.ndarray:
        """The command sequence advanced by one controller period: the next solve's start."""
        keep, frac = self._shift
        u_next = self._u_next
        u_next[:-1] = u[1:]
        u_next[-1] = u[-1]
        return keep * u + frac * u_next


def _upper_triangle_csc(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row and column indices of a dense n x n upper triangle in CSC order, and its indptr."""
    rows = np.concatenate([np.arange(j + 1) for j in range(n)])
    cols = np.concatenate([np.full(j + 1, j) for j in range(n)])
    indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
    return rows, cols, indptr


def _planned_slowing(plan: Plan, v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The plan's speed along the road `v` (its x(t) slope) at times `t` over its speed at
    `t[0]`."""
    v_t = np.interp(t, plan.t, v)
    return v_t / max(float(v_t[0]), 1e-6)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
