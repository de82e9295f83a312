"""Geometric paths: pieces of (x, y) over arc length, and theta over arc length."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# --------------------------------------------------------------------------------------------
# paths: pieces of (x, y) over arc length, and theta over arc length
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Line:
    """(x, y) = origin + sigma * direction, sigma in [0, length]."""

    origin: np.ndarray  # (2,), m
    direction: np.ndarray  # (2,), d(x, y)/ds (a unit vector, unless s is a rotation angle)
    length: float

    def eval(self, sig: np.ndarray):
        # column by column (origin + sig * direction): numpy's loops then run along sig
        pos = np.empty((sig.size, 2), order="F")
        np.add(self.origin[0], sig * self.direction[0], out=pos[:, 0])
        np.add(self.origin[1], sig * self.direction[1], out=pos[:, 1])
        d = np.broadcast_to(self.direction, pos.shape)
        return pos, d, np.zeros_like(pos)


@dataclass(frozen=True)
class _Arc:
    """(x, y) = center + radius (cos phi, sin phi), phi = angle0 + sense * sigma / radius."""

    center: np.ndarray  # (2,), m
    radius: float  # m
    angle0: float  # rad
    sense: float  # +1 counter-clockwise, -1 clockwise
    length: float  # m

    def eval(self, sig: np.ndarray):
        phi = self.angle0 + self.sense * sig / self.radius
        c, s = np.cos(phi), np.sin(phi)
        radial = np.stack([c, s], axis=-1)
        pos = self.center + self.radius * radial
        d = self.sense * np.stack([-s, c], axis=-1)
        return pos, d, -radial / self.radius


class _Theta:
    """theta(s): piecewise linear through (knots, values), kinks rounded by parabolas.

    Around knot c, over [knots[c] - widths[c], knots[c] + widths[c]], the slope changes
    linearly from one segment's to the next (a parabolic blend), so theta is C1 there.
    """

    def __init__(self, knots, values, widths):
        self.knots = np.asarray(knots, dtype=float)
        self.values = np.asarray(values, dtype=float)
        self.widths = np.asarray(widths, dtype=float)
        dk, dv = np.diff(self.knots), np.diff(self.values)
        self.slopes = np.divide(dv, dk, out=np.zeros_like(dv), where=dk > 0)

    def eval(self, s: np.ndarray):
        """theta, d theta / ds, d2 theta / ds2 at ``s`` (1-D); for one segment without blends
        the last two may be scalars (they broadcast where they are stored)."""
        if self.slopes.size == 1:  # one segment: no search, no blends; the same numbers
            return self.values[0] + self.slopes[0] * (s - self.knots[0]), self.slopes[0], 0.0
        i = np.clip(np.searchsorted(self.knots, s, side="right") - 1, 0, self.slopes.size - 1)
        th = self.values[i] + self.slopes[i] * (s - self.knots[i])
        d = self.slopes[i].copy()
        dd = np.zeros_like(s)
        for c in np.flatnonzero(self.widths > 0):
            w = self.widths[c]
            x = s - self.knots[c]
            m = np.abs(x) < w
            xm = x[m]
            dm = self.slopes[c] - self.slopes[c - 1]
            th[m] += dm * ((xm + w) ** 2 / (4.0 * w) - np.maximum(xm, 0.0))
            # the base slope at x = 0 is already the right-hand one (searchsorted "right")
            d[m] += dm * ((xm + w) / (2.0 * w) - (xm >= 0))
            dd[m] += dm / (2.0 * w)
        return th, d, dd


class _Path:
    """Pose q(s) = (x(s), y(s), theta(s)) for s in [0, length], with q'(s) and q''(s)."""

    def __init__(self, pieces: list, theta: _Theta):
        self.pieces = pieces
        self.theta = theta
        lengths = [p.length for p in pieces]
        self.starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
        self.length = float(np.sum(lengths))
        # q''(s) = 0 everywhere: one line, theta linear in s
        self.straight = (len(pieces) == 1 and isinstance(pieces[0], _Line)
                         and theta.slopes.size == 1)

    def eval(self, s: np.ndarray):
        """q, q', q'' at path parameters ``s`` (1-D), each (N, 3)."""
        s = np.clip(s, 0.0, self.length)
        # column-major (N, 3): each coordinate contiguous, for the column-wise arithmetic
        q, dq, ddq = (np.empty((s.size, 3), order="F") for _ in range(3))
        if len(self.pieces) == 1:  # one piece (a line): no masks needed, same numbers
            q[:, :2], dq[:, :2], ddq[:, :2] = self.pieces[0].eval(s - self.starts[0])
        else:
            k = np.clip(np.searchsorted(self.starts, s, side="right") - 1, 0,
                        len(self.pieces) - 1)
            for i, piece in enumerate(self.pieces):
                m = k == i
                q[m, :2], dq[m, :2], ddq[m, :2] = piece.eval(s[m] - self.starts[i])
        q[:, 2], dq[:, 2], ddq[:, 2] = self.theta.eval(s)
        return q, dq, ddq


