"""Figures of a run: RMS and max errors, power, currents, slack events (SI)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model.statics import slack as slack_mask
from .result import SimulationResult

__all__ = ["compute_metrics", "FLUCTUATION_WINDOW"]

# Window of the moving mean for the current fluctuation figure, s.
FLUCTUATION_WINDOW = 0.2


@njit(cache=True, error_model="numpy")
def _moving_mean_rows(x, w, out):
    """Centred moving mean of each row of ``x`` (n, T) over ``w`` samples, edges held (as
    ``np.pad(mode="edge")`` then a box filter); fills ``out`` (n, T).

    A running window sum with compensated (Kahan) additions: O(T) and more accurate than a
    convolution (error below one rounding of the mean, with no drift along the row). The rows
    advance together, so that their dependency chains overlap.
    """
    n, K = x.shape
    left = w // 2
    s = np.zeros(n)
    c = np.zeros(n)
    for k in range(w):
        idx = min(max(k - left, 0), K - 1)
        for i in range(n):
            y = x[i, idx] - c[i]
            t = s[i] + y
            c[i] = (t - s[i]) - y
            s[i] = t
    for i in range(n):
        out[i, 0] = s[i] / w
    for j in range(1, K):
        i_in = min(max(j + w - 1 - left, 0), K - 1)
        i_out = min(max(j - 1 - left, 0), K - 1)
        for i in range(n):
            si = s[i]
            ci = c[i]
            y = x[i, i_in] - ci
            t = si + y
            ci = (t - si) - y
            si = t
            y = -x[i, i_out] - ci
            t = si + y
            ci = (t - si) - y
            si = t
            s[i] = si
            c[i] = ci
            out[i, j] = si / w


def _moving_mean(x: np.ndarray, w: int) -> np.ndarray:
    """Centred moving mean over ``w`` samples along the time axis of ``x`` (T, n)."""
    if w <= 1:
        return x
    rows = np.ascontiguousarray(np.asarray(x, float).T)
    out = np.empty_like(rows)
    _moving_mean_rows(rows, int(w), out)
    return out.T


@njit(cache=True, error_model="numpy")
def _row_stats(a, b, diff, rms, amax, last):
    """Per row of ``e = a - b`` (or ``e = a`` when not ``diff``), rows (k, T): RMS
    ``sqrt(mean(e**2))``, ``max(|e|)`` (NaN if any is) and the last value, into the (k,)
    arrays ``rms``, ``amax``, ``last``. One pass, no temporaries; the sum of squares is
    accumulated in order (relative error below T * 2**-53, 1e-12 for a 10 s run at 1 kHz)."""
    k, T = a.shape
    for r in range(k):
        m = 0.0
        acc = 0.0
        nan = False
        for j in range(T):
            e = a[r, j] - b[r, j] if diff else a[r, j]
            acc += e * e
            v = abs(e)
            if v > m:
                m = v
            elif v != v:
                nan = True
        rms[r] = math.sqrt(acc / T)
        amax[r] = np.nan if nan else m
        last[r] = a[r, T - 1] - b[r, T - 1] if diff else a[r, T - 1]


def _rows(x) -> np.ndarray:
    """A time series (T, k) as contiguous, writeable rows (k, T): one signal per row (a view
    when the series is stored that way; read-only arrays would compile a second kernel
    signature)."""
    return np.require(np.asarray(x, float).T, float, ["C", "W"])


def _stats(a, b=None):
    """RMS, max |.|, last value per row of ``a - b`` (or ``a``), rows (k, T): see _row_stats."""
    out = np.empty((3, a.shape[0]))
    _row_stats(a, a if b is None else b, b is not None, out[0], out[1], out[2])
    return out


def compute_metrics(res: SimulationResult) -> dict:
    """Figures of a run: RMS and max errors, power, currents, slack events (SI).

    Returns
    -------
    dict
        ``rms_error`` and ``max_error`` (maps ``l1..ln, x, y, theta``), ``power``
        (``peak_mech_total``, ``rms_mech_total``, ``peak_elec_total``, ``energy_elec``),
        ``current`` (``rms``, ``peak``, ``fluctuation`` per motor: RMS about a 0.2 s moving
        mean), ``slack`` (per cable: ``events``, ``time``), ``final_error``, ``status``,
        ``duration``, ``steps``.
    """
    # Each signal as one contiguous row (k, T), reduced in one compiled pass per group.
    n = res.n
    rms_l, max_l, last_l = _stats(_rows(res.lengths), _rows(res.lengths_ref))
    rms_p, max_p, last_p = _stats(_rows(res.pose), _rows(res.pose_ref))
    rms = {f"l{i + 1}": float(rms_l[i]) for i in range(n)}
    mx = {f"l{i + 1}": float(max_l[i]) for i in range(n)}
    for j, k in enumerate(("x", "y", "theta")):
        rms[k] = float(rms_p[j])
        mx[k] = float(max_p[j])
    dt = float(res.t[1] - res.t[0]) if res.t.size > 1 else 1.0
    pm = _rows(res.power_mech)
    pe = _rows(res.power_elec)
    tot = np.empty((2, res.t.size))
    ptot, etot = tot[0], tot[1]
    ptot[:] = pm[0]
    etot[:] = pe[0]
    for i in range(1, n):  # summed over the cables in order, as np.sum(..., -1)
        ptot += pm[i]
        etot += pe[i]
    rms_tot, peak_tot, _ = _stats(tot)
    cur = _rows(res.current)
    w = max(1, int(round(FLUCTUATION_WINDOW / dt)))
    cur_rms, cur_peak, _ = _stats(cur)
    if w > 1:
        mean = np.empty_like(cur)
        _moving_mean_rows(cur, w, mean)
        fl_rms = _stats(cur, mean)[0]
    else:
        fl_rms = np.zeros(n)
    ten = _rows(res.tensions)
    t_max = np.max(ten, axis=1)
    t_min = np.min(ten, axis=1)
    sl = slack_mask(res.rig, ten.T).T  # the one slack threshold (statics.SLACK_RTOL)
    events = np.sum(sl[:, 1:] & ~sl[:, :-1], axis=1) + sl[:, 0]
    slack_n = np.sum(sl, axis=1)
    slack = {f"cable{i + 1}": {"events": int(events[i]), "time": float(slack_n[i] * dt)}
             for i in range(n)}
    return {
        "scenario": res.scenario.name,
        "status": res.status,
        "duration": float(res.t[-1]),
        "samples": int(res.t.size),
        "rms_error": rms,
        "max_error": mx,
        "final_error": {**{f"l{i + 1}": float(last_l[i]) for i in range(n)},
                        "x": float(last_p[0]), "y": float(last_p[1]),
                        "theta": float(last_p[2])},
        "power": {
            "peak_mech_total": float(peak_tot[0]),
            "rms_mech_total": float(rms_tot[0]),
            "peak_elec_total": float(peak_tot[1]),
            "energy_elec": float(np.sum(etot) * dt),
        },
        "current": {
            "rms": {f"i{i + 1}": float(cur_rms[i]) for i in range(n)},
            "peak": {f"i{i + 1}": float(cur_peak[i]) for i in range(n)},
            "fluctuation": {f"i{i + 1}": float(fl_rms[i]) for i in range(n)},
        },
        "tension": {
            "max": {f"t{i + 1}": float(t_max[i]) for i in range(n)},
            "min": {f"t{i + 1}": float(t_min[i]) for i in range(n)},
        },
        "slack": slack,
        "feasibility": res.feasibility,
    }

