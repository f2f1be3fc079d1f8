"""Inverse and forward dynamics of a hand over time series (Pinocchio RNEA and ABA).

Inverse dynamics: joint velocities and accelerations are the derivatives of an interpolating
spline through the angle samples (quintic by default: derivative errors O(h^4) for smooth data),
or second-order central differences; the torques are Pinocchio's RNEA at every sample.

Forward dynamics: Pinocchio's ABA with the torque input interpolated between its samples (Akima,
as the paper's MotionView model does, or linear), integrated by fixed-step classical RK4 on the
sample grid (optionally subdivided) or by SciPy's adaptive DOP853.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.interpolate import Akima1DInterpolator, make_interp_spline

from handdyn.errors import InputError, SimulationError
from handdyn.hand import Hand
from handdyn.timeseries import TimeSeries, check_time

DERIVATIVE_SCHEMES = ("spline", "central")
INTERPOLATIONS = ("akima", "linear")
INTEGRATORS = ("rk4", "adaptive")
SPLINE_DEGREE = 5
# RNEA batches below this size run in one thread: thread start-up costs more than it saves.
PARALLEL_MIN_BATCH = 2000


def _as_matrix(hand: Hand, data, what: str) -> np.ndarray:
    """Samples as an (N, nv) array in the hand's joint order; a TimeSeries may hold a subset."""
    if isinstance(data, TimeSeries):
        unknown = [n for n in data.names if n not in hand.joint_names]
        if unknown:
            raise InputError(f"unknown joint '{unknown[0]}' in {what}")
        return data.select(hand.joint_names)
    matrix = np.asarray(data, dtype=float)
    if matrix.ndim != 2 or matrix.shape[1] != hand.model.nv:
        raise InputError(f"{what} must have shape (N, {hand.model.nv}), got {matrix.shape}")
    return matrix


def _check_samples(time: np.ndarray, values: np.ndarray, what: str, min_samples: int) -> None:
    check_time(time)
    if time.size < min_samples:
        raise InputError(f"{what} has {time.size} samples, expected at least {min_samples}")
    if values.shape[0] != time.size:
        raise InputError(f"{what} has {values.shape[0]} samples for {time.size} times")
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        i, j = bad[0]
        raise InputError(f"{what} is not finite at t = {time[i]:g} s (column {j})")


def min_samples_for(scheme: str) -> int:
    return SPLINE_DEGREE + 1 if scheme == "spline" else 4


def joint_derivatives(time: np.ndarray, q: np.ndarray, scheme: str = "spline"):
    """Velocities [rad/s] and accelerations [rad/s^2] of sampled joint angles q (N, nv).

    ``spline``: derivatives of the quintic not-a-knot spline interpolating the samples.
    ``central``: second-order central differences on the (possibly non-uniform) grid: velocities
    by ``numpy.gradient`` (one-sided second order at the ends), accelerations by the three-point
    second difference, extrapolated linearly to the first and last samples.
    """
    if scheme == "spline":
        spline = make_interp_spline(time, q, k=SPLINE_DEGREE, axis=0)
        return spline(time, nu=1), spline(time, nu=2)
    if scheme == "central":
        v = np.gradient(q, time, axis=0, edge_order=2)
        h = np.diff(time)[:, None]
        slope = np.diff(q, axis=0) / h
        a = np.empty_like(q)
        a[1:-1] = 2.0 * np.diff(slope, axis=0) / (h[1:] + h[:-1])
        a[0] = a[1] + (a[1] - a[2]) * h[0] / h[1]
        a[-1] = a[-2] + (a[-2] - a[-3]) * h[-1] / h[-2]
        return v, a
    raise InputError(f"unknown derivative scheme '{scheme}': expected one of {DERIVATIVE_SCHEMES}")


def rnea_batch(
    model: pin.Model, q: np.ndarray, v: np.ndarray, a: np.ndarray, threads: int | None = None
) -> np.ndarray:
    """RNEA torques for N samples (arrays of shape (N, nv)), in [N m], shape (N, nv).

    Long batches run in Pinocchio's ``rneaInParallel`` on ``threads`` threads (default: all cores).
    """
    n = q.shape[0]
    threads = (os.cpu_count() or 1) if threads is None else threads
    if threads > 1 and n >= PARALLEL_MIN_BATCH:
        pool = pin.ModelPool(model, threads)
        tau = np.empty((model.nv, n), order="F")
        pin.rneaInParallel(threads, pool, q.T, v.T, a.T, tau)
        return tau.T
    data = model.createData()
    tau = np.empty((n, model.nv))
    for k in range(n):
        tau[k] = pin.rnea(model, data, q[k], v[k], a[k])
    return tau


def _force_samples(force, n: int) -> np.ndarray:
    forces = np.broadcast_to(np.asarray(force, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(forces)) or np.any(forces < 0):
        raise InputError("the pinch force must be finite and non-negative [N]")
    return forces


def inverse_dynamics(
    hand: Hand,
    time,
    q,
    *,
    gravity: bool | float = False,
    derivatives: str = "spline",
    threads: int | None = None,
    passive=None,
    pinch_force=None,
) -> TimeSeries:
    """Joint torques that produce the joint-angle trajectory q(t).

    Args:
        hand: The hand model.
        time: Sample times in [s], shape (N,), strictly increasing.
        q: Joint angles in [rad]: an (N, nv) array, or a TimeSeries (absent joints stay at 0).
        gravity: Off (the paper), on (True, 9.81 m/s^2 along -z of the base), or a magnitude.
        derivatives: ``spline`` (quintic interpolating spline) or ``central`` differences.
        threads: Threads for Pinocchio's ``rneaInParallel`` on long series (default: all cores).
        passive: :class:`handdyn.passive.PassiveElements`: the torques returned are then the
            active ones, RNEA - passive (the passive part: :func:`passive_torques`).
        pinch_force: A lateral pinch force in [N] (a number, or one per sample) between thumb
            and index (:mod:`handdyn.pinch`), as external forces.

    Returns:
        Torques in [N m], one channel per joint of the hand.
    """
    time = np.asarray(time, dtype=float)
    q = _as_matrix(hand, q, "joint angles")
    _check_samples(time, q, "joint angles", min_samples_for(derivatives))
    v, a = joint_derivatives(time, q, derivatives)
    model = hand.model_with_gravity(gravity)
    if pinch_force is None:
        tau = rnea_batch(model, q, v, a, threads)
    else:
        from handdyn.pinch import lateral_pinch_contact, pinch_fext

        forces = _force_samples(pinch_force, time.size)
        contact = lateral_pinch_contact(hand)
        data = model.createData()
        tau = np.empty_like(q)
        for k in range(time.size):
            pin.forwardKinematics(model, data, q[k])
            tau[k] = pin.rnea(model, data, q[k], v[k], a[k], pinch_fext(hand, data, forces[k], contact))
    if passive is not None:
        tau = tau - passive.torque(q, v)
    bad = np.argwhere(~np.isfinite(tau))
    if bad.size:
        i, j = bad[0]
        raise InputError(f"torque of {hand.joint_names[j]} is not finite at t = {time[i]:g} s (angles too large?)")
    return TimeSeries(time, tau, hand.joint_names, "N m")


def passive_torques(hand: Hand, time, q, passive, derivatives: str = "spline") -> TimeSeries:
    """The passive joint torques [N m] along the trajectory q(t) (velocities as in inverse_dynamics)."""
    time = np.asarray(time, dtype=float)
    q = _as_matrix(hand, q, "joint angles")
    _check_samples(time, q, "joint angles", min_samples_for(derivatives))
    v, _ = joint_derivatives(time, q, derivatives)
    return TimeSeries(time, passive.torque(q, v), hand.joint_names, "N m")


@dataclass(frozen=True)
class SimulationResult:
    """A forward simulation.

    Attributes:
        q: Joint angles in [rad] at the output times.
        v: Joint velocities in [rad/s] at the output times.
        evaluations: Number of forward-dynamics (ABA) evaluations used.
        integrator: ``rk4`` or ``adaptive``.
        interpolation: How the torque input was interpolated between samples.
    """

    q: TimeSeries
    v: TimeSeries
    evaluations: int
    integrator: str
    interpolation: str

    @property
    def time(self) -> np.ndarray:
        return self.q.time


def torque_interpolant(time: np.ndarray, tau: np.ndarray, interpolation: str = "akima"):
    """A callable t -> tau(t), (nv,) for scalar t, (M, nv) for an array of M times."""
    if interpolation == "akima":
        return Akima1DInterpolator(time, tau, axis=0)
    if interpolation == "linear":
        return make_interp_spline(time, tau, k=1, axis=0)
    raise InputError(f"unknown interpolation '{interpolation}': expected one of {INTERPOLATIONS}")


def _check_state(time: float, q: np.ndarray, v: np.ndarray, names) -> None:
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        joint = names[int(np.flatnonzero(~(np.isfinite(q) & np.isfinite(v)))[0])]
        raise SimulationError(
            f"simulation diverged: {joint} is not finite at t = {time:g} s (torques too large, or a step too "
            "coarse for stiff passive elements: try more substeps)"
        )


def _hermite(edges, y, dy, time):
    """Cubic Hermite interpolation of knots (edges, y, dy) at ``time`` (all inside [edges])."""
    k = np.clip(np.searchsorted(edges, time, side="right") - 1, 0, edges.size - 2)
    h = (edges[k + 1] - edges[k])[:, None]
    s = (time[:, None] - edges[k][:, None]) / h
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * y[k] + (s3 - 2 * s2 + s) * h * dy[k]
            + (-2 * s3 + 3 * s2) * y[k + 1] + (s3 - s2) * h * dy[k + 1])


def _dynamics(model, data, passive):
    """ABA, with the passive torques added to the input when there are any."""
    if passive is None:
        return lambda q, v, tau: pin.aba(model, data, q, v, tau)
    return lambda q, v, tau: pin.aba(model, data, q, v, tau + passive.torque(q, v))


def _rk4(model, data, time, q0, v0, torque, substeps, stride, names, passive=None):
    """Classical RK4: ``substeps`` equal steps per sample interval, or one step per ``stride``
    sample intervals (the samples in between by cubic Hermite interpolation, O(h^4) like RK4)."""
    if stride > 1:
        knots = np.arange(0, time.size, stride)
        if knots[-1] != time.size - 1:
            knots = np.append(knots, time.size - 1)
        edges = time[knots]
    else:
        edges = np.concatenate(
            [np.linspace(time[k], time[k + 1], substeps + 1)[:-1] for k in range(time.size - 1)] + [time[-1:]]
        )
    steps = edges.size - 1
    h_all = np.diff(edges)
    tau_edges, tau_mids = torque(edges), torque(edges[:-1] + 0.5 * h_all)
    q_edge, v_edge, a_edge = (np.empty((edges.size, q0.size)) for _ in range(3))
    q, v = q0.copy(), v0.copy()
    aba = _dynamics(model, data, passive)
    for step in range(steps):
        h = h_all[step]
        half = 0.5 * h
        a1 = aba(q, v, tau_edges[step])
        q_edge[step], v_edge[step], a_edge[step] = q, v, a1
        v2 = v + half * a1
        a2 = aba(q + half * v, v2, tau_mids[step])
        v3 = v + half * a2
        a3 = aba(q + half * v2, v3, tau_mids[step])
        v4 = v + h * a3
        a4 = aba(q + h * v3, v4, tau_edges[step + 1])
        q = q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        if step % 256 == 255:  # NaN propagates: checking now and then catches divergence
            _check_state(edges[step + 1], q, v, names)
    _check_state(edges[-1], q, v, names)
    q_edge[-1], v_edge[-1] = q, v
    evaluations = 4 * steps
    if stride == 1 and substeps == 1:
        return q_edge, v_edge, evaluations
    if stride == 1:
        return q_edge[::substeps], v_edge[::substeps], evaluations
    a_edge[-1] = aba(q, v, tau_edges[-1])
    q_out, v_out = _hermite(edges, q_edge, v_edge, time), _hermite(edges, v_edge, a_edge, time)
    q_out[knots], v_out[knots] = q_edge, v_edge  # exact at the steps
    return q_out, v_out, evaluations + 1


def _adaptive(model, data, time, q0, v0, torque, rtol, atol, names, passive=None):
    from scipy.integrate import solve_ivp  # imported here: it costs a command line 0.3 s to load

    nq = q0.size
    aba = _dynamics(model, data, passive)

    def rhs(t, x):
        return np.concatenate([x[nq:], aba(x[:nq], x[nq:], torque(t))])

    solution = solve_ivp(
        rhs, (time[0], time[-1]), np.concatenate([q0, v0]), method="DOP853",
        t_eval=time, rtol=rtol, atol=atol,
    )
    if not solution.success or solution.y.shape[1] != time.size:
        raise SimulationError(f"adaptive integration failed: {solution.message}")
    q_out, v_out = solution.y[:nq].T, solution.y[nq:].T
    _check_state(time[-1], q_out[-1], v_out[-1], names)
    return q_out, v_out, int(solution.nfev)


def simulate(
    hand: Hand,
    time,
    tau,
    q0=None,
    v0=None,
    *,
    gravity: bool | float = False,
    integrator: str = "rk4",
    interpolation: str = "akima",
    substeps: int = 1,
    stride: int = 1,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    passive=None,
) -> SimulationResult:
    """Forward dynamics: the motion that the joint torques tau(t) produce.

    Args:
        hand: The hand model.
        time: Torque sample times in [s], strictly increasing; also the output times.
        tau: Torques in [N m]: an (N, nv) array or a TimeSeries (absent joints get no torque).
        q0: Initial angles in [rad] (default: q = 0, the initial pose).
        v0: Initial velocities in [rad/s] (default: rest).
        gravity: As in :func:`inverse_dynamics`; off by default (the paper).
        integrator: ``rk4`` (fixed step: the sample interval / ``substeps``, or ``stride``
            sample intervals) or ``adaptive`` (SciPy DOP853 with ``rtol`` and ``atol``).
        interpolation: Torque between samples: ``akima`` or ``linear``.
        passive: :class:`handdyn.passive.PassiveElements` added to the (active) torques.

    Returns:
        A :class:`SimulationResult` with ``evaluations``, the number of ABA calls.

    Raises:
        SimulationError: if the state stops being finite (names the joint and time).
    """
    time = np.asarray(time, dtype=float)
    tau = _as_matrix(hand, tau, "torques")
    _check_samples(time, tau, "torques", 2)
    nv = hand.model.nv
    q0 = np.zeros(nv) if q0 is None else np.asarray(q0, dtype=float).reshape(nv)
    v0 = np.zeros(nv) if v0 is None else np.asarray(v0, dtype=float).reshape(nv)
    if interpolation == "akima" and time.size < 3:
        interpolation = "linear"  # Akima needs three points; two define a line anyway
    torque = torque_interpolant(time, tau, interpolation)
    model = hand.model_with_gravity(gravity)
    data = model.createData()
    if integrator == "rk4":
        if int(substeps) < 1 or int(stride) < 1 or (int(substeps) > 1 and int(stride) > 1):
            raise InputError(f"substeps ({substeps}) and stride ({stride}) must be positive integers, one of them 1")
        q, v, evaluations = _rk4(model, data, time, q0, v0, torque, int(substeps), int(stride), hand.joint_names, passive)
    elif integrator == "adaptive":
        q, v, evaluations = _adaptive(model, data, time, q0, v0, torque, rtol, atol, hand.joint_names, passive)
    else:
        raise InputError(f"unknown integrator '{integrator}': expected one of {INTEGRATORS}")
    return SimulationResult(
        q=TimeSeries(time, q, hand.joint_names, "rad"),
        v=TimeSeries(time, v, hand.joint_names, "rad/s"),
        evaluations=evaluations,
        integrator=integrator,
        interpolation=interpolation,
    )
