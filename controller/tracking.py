"""Object tracking: a constant-acceleration Kalman filter per sensed object, in the road frame.

Each track runs an interacting-multiple-model (IMM) pair of constant-acceleration filters that
differ only in their white-jerk noise: a steady model, quiet enough that a constant acceleration
is estimated to a fraction of 1 m/s^2, and a manoeuvre model that follows the onset of hard
braking within a few cycles. The IMM weighs them by how well each predicted the measurement.

The sensor reports each object relative to the ego's front bumper in the ego's body axes, taken
at `t_measured` (earlier than the cycle when the sensor has latency). Each measurement is moved
into the road frame with the ego pose of its own time (a short pose history, interpolated), so
latency does not smear the ego's motion into the object's. A track's filter state stays at the
time of its last measurement; what the tracker reports is that state predicted to the current
cycle, so coasting through dropouts is the same prediction as compensating latency.

A road user that brakes stops; it does not reverse. The constant-acceleration model would
carry a braking object's deceleration past standstill (within the prediction to the cycle, and
in the filter itself, whose deceleration estimate lingers for a while after the stop), so the
reported estimate stops at zero speed along the object's heading: constant acceleration until
the speed there is zero, then standstill (no speed nor deceleration along the heading).

Association: a measurement first goes to the track that last took the same sensor id, if it
lies within `id_gate_distance` of that track's prediction; the rest are assigned by global
nearest neighbour (Hungarian method on the Mahalanobis distance) inside the chi-square gate.
Unassigned measurements start tentative tracks, which are reported once they have
`confirm_hits` updates. A track not updated for `max_coast_time` is deleted.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from numpy.linalg import LinAlgError, _umath_linalg

from controller.chi_square import chi_square_quantile
from controller.types import EgoState, ObjectClass, SensedObject
from controller.vehicle import VehicleConfig


@dataclass(frozen=True)
class TrackingConfig:
    """Filter noise, gating and track management. Defaults are the `paper` profile."""

    sigma_position: float = 0.3  # m, assumed 1-sigma position noise of the sensor
    sigma_velocity: float = 0.3  # m/s, assumed 1-sigma velocity noise of the sensor
    use_velocity: bool = True  # fuse the sensor's velocity (else position only)
    jerk_psd_long: float = 0.3  # m^2/s^5, steady model's white-jerk density along the road
    jerk_psd_lat: float = 0.3  # m^2/s^5, steady model's white-jerk density across the road
    manoeuvre_psd_factor: float = 30.0  # manoeuvre model's jerk density over the steady one's
    manoeuvre_onset_rate: float = 0.05  # 1/s, IMM switching rate steady -> manoeuvre
    manoeuvre_end_rate: float = 2.0  # 1/s, IMM switching rate manoeuvre -> steady
    init_sigma_velocity: float = 10.0  # m/s, birth uncertainty when velocity is not fused
    init_sigma_accel: float = 5.0  # m/s^2, birth uncertainty of the acceleration
    gate_probability: float = 0.9999  # chi-square gate on the innovation (no id match)
    id_gate_distance: float = 3.0  # m, largest jump a measurement keeping its sensor id may make
    confirm_hits: int = 3  # updates before a track is reported
    max_coast_time: float = 0.5  # s without an update before a track is deleted
    pose_history_time: float = 1.0  # s of ego poses kept to place delayed measurements

    def __post_init__(self) -> None:
        positive = (
            "sigma_position",
            "sigma_velocity",
            "jerk_psd_long",
            "jerk_psd_lat",
            "manoeuvre_psd_factor",
            "manoeuvre_onset_rate",
            "manoeuvre_end_rate",
            "init_sigma_velocity",
            "init_sigma_accel",
            "id_gate_distance",
            "max_coast_time",
            "pose_history_time",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, float | int) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"TrackingConfig.{name} must be finite and > 0, got {value!r}")
        if not 0.0 < self.gate_probability < 1.0:
            raise ValueError(
                f"TrackingConfig.gate_probability must be in (0, 1), got {self.gate_probability!r}"
            )
        if self.confirm_hits < 1:
            raise ValueError(f"TrackingConfig.confirm_hits must be >= 1, got {self.confirm_hits!r}")


@dataclass(frozen=True)
class TrackEstimate:
    """A confirmed track predicted to the current cycle (road frame, footprint centre)."""

    track_id: int
    sensor_id: int
    x: float
    y: float
    vx: float
    vy: float
    ax: float
    ay: float
    length: float
    width: float
    heading: float
    cls: ObjectClass
    age: float  # s since birth
    coast_time: float  # s since the last update
    manoeuvre_probability: float  # IMM weight of the manoeuvre model at the last update
    cov: np.ndarray  # 6x6 covariance of (x, vx, ax, y, vy, ay)


@dataclass(frozen=True)
class _Measurement:
    obj: SensedObject
    z: np.ndarray  # road frame: x, y, vx, vy
    heading: float


class _Track:
    """Mutable filter state of one track: one state per IMM model, at the last update time."""

    def __init__(self, track_id: int, meas: _Measurement, cfg: TrackingConfig) -> None:
        self.track_id = track_id
        self.t = meas.obj.t_measured
        self.t_birth = meas.obj.t_measured
        self.hits = 1
        sv = cfg.sigma_velocity if cfg.use_velocity else cfg.init_sigma_velocity
        vx0, vy0 = (meas.z[2], meas.z[3]) if cfg.use_velocity else (0.0, 0.0)
        state = np.array([meas.z[0], vx0, 0.0, meas.z[1], vy0, 0.0])
        axis_var = [cfg.sigma_position**2, sv**2, cfg.init_sigma_accel**2]
        cov = np.diag(axis_var + axis_var)
        self.states = np.stack([state, state])  # (model, 6): steady, manoeuvre
        self.covs = np.stack([cov, cov])  # (model, 6, 6)
        self.mu = (0.5, 0.5)  # model weights
        self.take_attributes(meas)

    def take_attributes(self, meas: _Measurement) -> None:
        self.sensor_id = meas.obj.id
        self.length = meas.obj.length
        self.width = meas.obj.width
        self.heading = meas.heading
        self.cls = meas.obj.cls


@dataclass(frozen=True)
class _MotionModel:
    """Everything the IMM prediction over one ``dt`` needs, built once per distinct ``dt``."""

    f: np.ndarray  # 6x6 transition
    f_t: np.ndarray  # its transpose, contiguous
    q: np.ndarray  # (model, 6, 6) process noise
    p_on: float  # probability of switching steady -> manoeuvre within dt
    p_off: float  # probability of switching manoeuvre -> steady within dt


def _transition(dt: float) -> np.ndarray:
    axis = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    f = np.zeros((6, 6))
    f[:3, :3] = axis
    f[3:, 3:] = axis
    return f


def _process_noise(dt: float, psd_long: float, psd_lat: float) -> np.ndarray:
    """Discrete white-jerk noise for one step of ``dt`` on each axis."""
    d2, d3, d4, d5 = dt**2, dt**3, dt**4, dt**5
    axis = np.array(
        [[d5 / 20.0, d4 / 8.0, d3 / 6.0], [d4 / 8.0, d3 / 3.0, d2 / 2.0], [d3 / 6.0, d2 / 2.0, dt]]
    )
    q = np.zeros((6, 6))
    q[:3, :3] = psd_long * axis
    q[3:, 3:] = psd_lat * axis
    return q


def _slogdet(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sign and log-determinant of each matrix of the stack, numpy's LAPACK gufunc called as
    `np.linalg.slogdet` calls it (its checks of shape and type cost more than the work)."""
    return _umath_linalg.slogdet(s, signature="d->dd")


def _inverse(s: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """The inverse of each matrix of the stack, as `np.linalg.inv` computes it (the same gufunc),
    refused as it refuses a singular one: `sign` is the stack's determinant sign from
    `_slogdet`, 0 exactly when LAPACK's LU of the matrix (the same factorization) has a zero
    pivot."""
    if 0.0 in sign.tolist():
        raise LinAlgError("Singular matrix")
    return _umath_linalg.inv(s, signature="d->d")


def _stopped(
    state: np.ndarray, then: list[float], dt: float, c: float, s: float
) -> tuple[float, float, float, float, float, float]:
    """The state `state` (x, vx, ax, y, vy, ay), predicted over `dt` from `then` at constant
    acceleration, with the object stopped along its heading (cos `c`, sin `s`): it travels
    along the heading only until its speed there is zero (nothing when it had none), then
    stands, with no speed nor acceleration along the heading left."""
    x, vx, ax, y, vy, ay = state.tolist()
    u0 = then[1] * c + then[4] * s  # speed along the heading at the last update
    a_u = ax * c + ay * s  # < 0: braking
    u = vx * c + vy * s
    travelled = u0 * dt + 0.5 * a_u * dt * dt  # along the heading, as predicted
    stop = -0.5 * u0 * u0 / a_u if u0 > 0.0 else 0.0  # to standstill
    shift = stop - travelled
    return x + shift * c, vx - u * c, ax - a_u * c, y + shift * s, vy - u * s, ay - a_u * s


class Tracker:
    """Keeps one track per object from the sensor's object lists."""

    def __init__(self, config: TrackingConfig, vehicle: VehicleConfig) -> None:
        self._cfg = config
        self._vehicle = vehicle
        # The measurement matrix H only picks state components: (x, y, vx, vy) or (x, y).
        if config.use_velocity:
            self._measured = np.array([0, 3, 1, 4])
            self._r = np.diag([config.sigma_position**2] * 2 + [config.sigma_velocity**2] * 2)
        else:
            self._measured = np.array([0, 3])
            self._r = np.diag([config.sigma_position**2] * 2)
        self._gate = chi_square_quantile(self._measured.size, config.gate_probability)
        self._models: dict[float, _MotionModel] = {}
        self.reset()

    def reset(self) -> None:
        """Forget every track and the ego pose history."""
        self._tracks: list[_Track] = []
        self._next_id = 1
        self._poses: list[tuple[float, float, float, float]] = []  # t, bumper x, y, yaw
        self._pose_times: list[float] = []  # the poses' t, for bisection
        self._t: float | None = None
        self._predictions = {}

    def step(self, ego: EgoState, objects: tuple[SensedObject, ...]) -> tuple[TrackEstimate, ...]:
        """Fuse one object list; return the confirmed tracks predicted to ``ego.t``."""
        t = ego.t
        if self._t is not None and t < self._t:
            raise ValueError(f"tracking: time went backwards from {self._t} s to {t} s")
        self._t = t
        self._predictions: dict[tuple[int, float, float], tuple] = {}
        self._remember_pose(ego)
        measurements = [self._to_road(obj, t) for obj in objects]
        ids = [m.obj.id for m in measurements]
        if len(set(ids)) != len(ids):
            raise ValueError(f"tracking: duplicate object ids in one object list: {sorted(ids)}")
        for meas_index, track in self._associate(measurements):
            self._update(track, measurements[meas_index])
        self._tracks = [tr for tr in self._tracks if t - tr.t <= self._cfg.max_coast_time]
        return tuple(
            self._estimate(tr, t) for tr in self._tracks if tr.hits >= self._cfg.confirm_hits
        )

    def _remember_pose(self, ego: EgoState) -> None:
        front = self._vehicle.cg_to_front
        bx = ego.x + front * math.cos(ego.yaw)
        by = ego.y + front * math.sin(ego.yaw)
        if self._poses and self._poses[-1][0] == ego.t:
            self._poses[-1] = (ego.t, bx, by, ego.yaw)
        else:
            self._poses.append((ego.t, bx, by, ego.yaw))
            self._pose_times.append(ego.t)
        horizon = ego.t - self._cfg.pose_history_time
        while len(self._poses) > 1 and self._poses[1][0] <= horizon:
            self._poses.pop(0)
            self._pose_times.pop(0)

    def _pose_at(self, t: float) -> tuple[float, float, float]:
        """Ego bumper pose at ``t``, interpolated in the history (held at its ends)."""
        k = bisect.bisect_left(self._pose_times, t)
        if k <= 0:
            return self._poses[0][1:]
        if k >= len(self._poses):
            return self._poses[-1][1:]
        (t0, x0, y0, w0), (t1, x1, y1, w1) = self._poses[k - 1], self._poses[k]
        s = (t - t0) / (t1 - t0)
        dw = math.remainder(w1 - w0, 2.0 * math.pi)
        return x0 + s * (x1 - x0), y0 + s * (y1 - y0), w0 + s * dw

    def _to_road(self, obj: SensedObject, t: float) -> _Measurement:
        values = (obj.t_measured, obj.x, obj.y, obj.vx, obj.vy, obj.length, obj.width, obj.heading)
        if not all(map(math.isfinite, values)):
            raise ValueError(f"tracking: object {obj.id} has a non-finite field: {obj}")
        if obj.t_measured > t + 1e-9:
            raise ValueError(
                f"tracking: object {obj.id} measured at {obj.t_measured} s, after the cycle {t} s"
            )
        if obj.length <= 0.0 or obj.width <= 0.0:
            raise ValueError(f"tracking: object {obj.id} has a non-positive size: {obj}")
        bx, by, yaw = self._pose_at(obj.t_measured)
        c, s = math.cos(yaw), math.sin(yaw)
        z = np.array(
            [
                bx + c * obj.x - s * obj.y,
                by + s * obj.x + c * obj.y,
                c * obj.vx - s * obj.vy,
                s * obj.vx + c * obj.vy,
            ]
        )
        return _Measurement(obj=obj, z=z, heading=yaw + obj.heading)

    def _motion_model(self, dt: float) -> _MotionModel:
        """Transition, per-model process noise and IMM switching over ``dt`` (cached)."""
        model = self._models.get(dt)
        if model is None:
            cfg = self._cfg
            q = np.stack(
                [
                    _process_noise(dt, k * cfg.jerk_psd_long, k * cfg.jerk_psd_lat)
                    for k in (1.0, cfg.manoeuvre_psd_factor)
                ]
            )
            f = _transition(dt)
            if len(self._models) > 256:
                self._models.clear()
            model = self._models[dt] = _MotionModel(
                f=f,
                f_t=np.ascontiguousarray(f.T),
                q=q,
                p_on=1.0 - math.exp(-cfg.manoeuvre_onset_rate * dt),
                p_off=1.0 - math.exp(-cfg.manoeuvre_end_rate * dt),
            )
        return model

    def _predicted_models(
        self, track: _Track, t: float
    ) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
        """Each model's state (2, 6) and covariance (2, 6, 6) at ``t`` after IMM mixing, and the
        model weights; cached for the track's current state.

        With two models the mixed model j is a_j * model 0 + b_j * model 1 (a_j + b_j = 1), and
        the spread of the mixture around it is a_j * b_j * (x0 - x1)(x0 - x1)^T.
        """
        dt = t - track.t
        if dt <= 0.0:
            return track.states, track.covs, track.mu
        key = (track.track_id, track.t, t)
        cached = self._predictions.get(key)
        if cached is not None:
            return cached
        model = self._motion_model(dt)
        p_on, p_off = model.p_on, model.p_off
        mu0, mu1 = track.mu
        w0 = (1.0 - p_on) * mu0 + p_off * mu1
        w1 = p_on * mu0 + (1.0 - p_off) * mu1
        a0, b0 = (1.0 - p_on) * mu0 / w0, p_off * mu1 / w0
        a1, b1 = p_on * mu0 / w1, (1.0 - p_off) * mu1 / w1
        mix = np.array([[a0, b0], [a1, b1]])  # mix[j, i]: share of model i in mixed model j
        delta = track.states[0] - track.states[1]
        spread = np.array([a0 * b0, a1 * b1])[:, None, None] * (delta[:, None] * delta)
        mixed_covs = (mix @ track.covs.reshape(2, 36)).reshape(2, 6, 6) + spread
        states = mix @ track.states @ model.f_t
        covs = model.f @ mixed_covs @ model.f_t + model.q
        result = (states, covs, (w0, w1))
        self._predictions[key] = result
        return result

    @staticmethod
    def _combined(
        states: np.ndarray, covs: np.ndarray, weights: tuple[float, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The IMM mixture's mean and covariance (the same two-model spread as in mixing)."""
        w0, w1 = weights
        w = np.array(weights)
        delta = states[0] - states[1]
        x = w @ states
        p = (w @ covs.reshape(2, 36)).reshape(6, 6) + (w0 * w1) * (delta[:, None] * delta)
        return x, p

    def _innovations(
        self, states: np.ndarray, covs: np.ndarray, meas: _Measurement
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per model: H P (2, m, 6), the innovation (2, m) and its covariance (2, m, m)."""
        measured = self._measured
        hp = covs.take(measured, axis=1)
        nu = meas.z[: measured.size] - states.take(measured, axis=1)
        s = hp.take(measured, axis=2) + self._r
        return hp, nu, s

    def _distance2(self, track: _Track, meas: _Measurement) -> float:
        """Squared Mahalanobis distance of the innovation under the model that fits it best.

        Infinite for a measurement older than the track's state (out of sequence).
        """
        if meas.obj.t_measured < track.t:
            return math.inf
        states, covs, _ = self._predicted_models(track, meas.obj.t_measured)
        _, nu, s = self._innovations(states, covs, meas)
        return float(np.min((nu * np.linalg.solve(s, nu[..., None])[..., 0]).sum(axis=1)))

    def _id_gate_passed(self, track: _Track, meas: _Measurement) -> bool:
        """Whether a measurement with the track's sensor id is close enough to be the same object.

        A plain distance, not the chi-square gate: sensor ids are usually right, and a sensor
        noisier than the configured noise must not split its tracks.
        """
        if meas.obj.t_measured < track.t:
            return False
        states, _, (w0, w1) = self._predicted_models(track, meas.obj.t_measured)
        (x0, y0), (x1, y1) = states[:, ::3].tolist()
        dx, dy = meas.z[0] - (w0 * x0 + w1 * x1), meas.z[1] - (w0 * y0 + w1 * y1)
        return math.hypot(dx, dy) <= self._cfg.id_gate_distance

    def _associate(self, measurements: list[_Measurement]) -> list[tuple[int, _Track]]:
        """Pairs (measurement index, track); unpaired measurements start new tracks."""
        pairs: list[tuple[int, _Track]] = []
        free_tracks = list(self._tracks)
        free_meas = list(range(len(measurements)))
        by_sensor_id = {tr.sensor_id: tr for tr in free_tracks}
        for i in list(free_meas):
            track = by_sensor_id.get(measurements[i].obj.id)
            if track is not None and self._id_gate_passed(track, measurements[i]):
                pairs.append((i, track))
                free_tracks.remove(track)
                free_meas.remove(i)
        if free_tracks and free_meas:
            # imported on use: scipy.optimize takes long to import and most cycles never get here
            from scipy.optimize import linear_sum_assignment

            cost = np.array(
                [[self._distance2(tr, measurements[i]) for tr in free_tracks] for i in free_meas]
            )
            big = 1e6 * self._gate
            rows, cols = linear_sum_assignment(np.where(cost <= self._gate, cost, big))
            taken = set()
            for r, c in zip(rows, cols, strict=True):
                if cost[r, c] <= self._gate:
                    pairs.append((free_meas[r], free_tracks[c]))
                    taken.add(free_meas[r])
            free_meas = [i for i in free_meas if i not in taken]
        for i in free_meas:
            self._tracks.append(_Track(self._next_id, measurements[i], self._cfg))
            self._next_id += 1
        return pairs

    def _update(self, track: _Track, meas: _Measurement) -> None:
        """Kalman update of both models, then the IMM weights from their likelihoods."""
        states, covs, (w0, w1) = self._predicted_models(track, meas.obj.t_measured)
        hp, nu, s = self._innovations(states, covs, meas)
        sign, logdet = _slogdet(s)
        s_inv = _inverse(s, sign)
        ph_t = hp.transpose(0, 2, 1)  # P H^T, as P is symmetric
        s_inv_nu = s_inv @ nu[..., None]
        covs = covs - ph_t @ s_inv @ hp
        track.states = states + (ph_t @ s_inv_nu)[..., 0]
        track.covs = 0.5 * (covs + covs.transpose(0, 2, 1))
        (d2_0, d2_1) = (nu[:, None, :] @ s_inv_nu)[:, 0, 0].tolist()
        (logdet0, logdet1) = logdet.tolist()
        post0 = math.log(w0) - 0.5 * (d2_0 + logdet0)
        post1 = math.log(w1) - 0.5 * (d2_1 + logdet1)
        top = max(post0, post1)
        post0, post1 = math.exp(post0 - top), math.exp(post1 - top)
        mu0 = max(post0 / (post0 + post1), 1e-6)
        mu1 = max(post1 / (post0 + post1), 1e-6)
        track.mu = (mu0 / (mu0 + mu1), mu1 / (mu0 + mu1))
        track.t = meas.obj.t_measured
        track.hits += 1
        track.take_attributes(meas)

    def _estimate(self, track: _Track, t: float) -> TrackEstimate:
        state, cov = self._combined(*self._predicted_models(track, t))
        x, vx, ax, y, vy, ay = state.tolist()
        c, s = math.cos(track.heading), math.sin(track.heading)
        if ax * c + ay * s < 0.0 and vx * c + vy * s <= 0.0:  # braked past standstill
            then, _ = self._combined(track.states, track.covs, track.mu)
            x, vx, ax, y, vy, ay = _stopped(state, then.tolist(), t - track.t, c, s)
        return TrackEstimate(
            track_id=track.track_id,
            sensor_id=track.sensor_id,
            x=x,
            y=y,
            vx=vx,
            vy=vy,
            ax=ax,
            ay=ay,
            length=track.length,
            width=track.width,
            heading=track.heading,
            cls=track.cls,
            age=t - track.t_birth,
            coast_time=t - track.t,
            manoeuvre_probability=track.mu[1],
            cov=cov,
        )
