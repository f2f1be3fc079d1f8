"""Piecewise-polynomial interpolation for the fixed-step integrators.

A fixed-step integrator needs the torque input at its stage times only (a few hundred points).
SciPy's ``Akima1DInterpolator`` builds a ``PPoly`` over every sample first, which costs more
than the whole integration (7 ms for 4600 samples of 15 joints); :class:`Interpolant`
computes the same Akima slopes in a few vectorised passes and evaluates the cubic only at the
points asked for. :func:`quintic_hermite` builds the dense output of an RK4 run. Both are
tested against SciPy (``Akima1DInterpolator``, ``BPoly.from_derivatives``).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly

# SciPy's Akima1DInterpolator treats a breakpoint as flat (slope = mean of the neighbouring
# secants) where its weights fall below this fraction of their largest value; kept equal to it.
AKIMA_BREAK = 1e-9


def akima_slopes(x: np.ndarray, y: np.ndarray, batched: bool = False) -> np.ndarray:
    """Akima's derivative estimates at the samples (x (N,), y (N, ...)), as SciPy computes them;
    ``batched``: y is (N, B, ...), B series each as SciPy would take it alone."""
    if y.shape[0] == 2:
        return np.broadcast_to((y[1] - y[0]) / (x[1] - x[0]), y.shape).copy()
    dx = np.diff(x).reshape((-1,) + (1,) * (y.ndim - 1))
    m = np.empty((x.size + 3,) + y.shape[1:])
    m[2:-2] = np.diff(y, axis=0) / dx
    m[1] = 2.0 * m[2] - m[3]
    m[0] = 2.0 * m[1] - m[2]
    m[-2] = 2.0 * m[-3] - m[-4]
    m[-1] = 2.0 * m[-2] - m[-3]
    dm = np.abs(np.diff(m, axis=0))
    f1, f2 = dm[2:], dm[:-2]
    f12 = f1 + f2
    with np.errstate(invalid="ignore", divide="ignore"):
        slopes = m[1:-2] + (f2 / f12) * (m[2:-1] - m[1:-2])
    # The cutoff is relative to the largest weight of the whole series, as in SciPy.
    largest = f12.max(axis=tuple(a for a in range(f12.ndim) if a != 1), keepdims=True) if batched else f12.max()
    flat = f12 <= AKIMA_BREAK * largest
    if flat.any():
        slopes[flat] = (0.5 * (m[3:] + m[:-3]))[flat]
    return slopes


def _locate(x: np.ndarray, xq: np.ndarray):
    """Interval index of each query point (clipped to the ends) and its offset in that interval."""
    k = np.clip(np.searchsorted(x, xq, side="right") - 1, 0, x.size - 2)
    return k, x[k + 1] - x[k], xq - x[k]


class Interpolant:
    """Samples y (N, ...) at times x, interpolated at any points: ``akima`` (SciPy's Akima, from
    three samples) or ``linear``; ``batched``: y is (N, B, ...), B independent series."""

    def __init__(self, x: np.ndarray, y: np.ndarray, method: str, batched: bool = False):
        self.x, self.y, self.method = x, y, method
        self._slopes = akima_slopes(x, y, batched) if method == "akima" and x.size >= 3 else None

    def at(self, xq: np.ndarray) -> np.ndarray:
        k, h, d = _locate(self.x, xq)
        shape = (-1,) + (1,) * (self.y.ndim - 1)
        h, s = h.reshape(shape), (d / h).reshape(shape)
        y0, y1 = self.y[k], self.y[k + 1]
        if self._slopes is None:
            return (1.0 - s) * y0 + s * y1
        s2 = s * s
        s3 = s2 * s
        return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * self._slopes[k]
                + (3 * s2 - 2 * s3) * y1 + (s3 - s2) * h * self._slopes[k + 1])


def interpolate_at(x: np.ndarray, y: np.ndarray, xq: np.ndarray, method: str) -> np.ndarray:
    """Samples y (N, ...) at x, interpolated at xq: ``akima`` (SciPy's Akima) or ``linear``."""
    return Interpolant(x, y, method).at(xq)


# Power-basis coefficients (rows: s^0 .. s^5) of the quintic Hermite basis on s in [0, 1], for
# the nodal values y0, h y0', h^2 y0'', y1, h y1', h^2 y1'' (columns).
_QUINTIC = np.array([
    [1, 0, 0, 0, 0, 0],
    [0, 1, 0, 0, 0, 0],
    [0, 0, 0.5, 0, 0, 0],
    [-10, -6, -1.5, 10, -4, 0.5],
    [15, 8, 1.5, -15, 7, -1],
    [-6, -3, -0.5, 6, -3, 0.5],
])


def quintic_hermite(x: np.ndarray, y: np.ndarray, dy: np.ndarray, ddy: np.ndarray) -> PPoly:
    """The C2 piecewise quintic through (x, y) with first and second derivatives dy, ddy at the
    knots, as a SciPy ``PPoly`` (same polynomial as ``BPoly.from_derivatives``, which builds it
    interval by interval in Python)."""
    h = np.diff(x).reshape((-1,) + (1,) * (y.ndim - 1))
    nodes = np.stack([y[:-1], h * dy[:-1], h * h * ddy[:-1], y[1:], h * dy[1:], h * h * ddy[1:]])
    coefficients = np.tensordot(_QUINTIC, nodes, axes=(1, 0))  # (6, intervals, ...) in powers of s
    coefficients /= h[None] ** np.arange(6).reshape((6,) + (1,) * y.ndim)  # powers of (t - x_k)
    return PPoly.construct_fast(coefficients[::-1].copy(), x)
