"""Compiled Mamdani inference over one packed float64 array (paper section 4.2, Eq. 16's F[.]).

The simulator's compiled loop, the simulated board and the Python controllers all evaluate a
fuzzy system through :func:`fis_eval`, so they compute identically. A system is packed by
:meth:`pedestal_core.fuzzy.FuzzySystem.pack` into one 1-D float64 array:

===========================  =========================================================
slice                        content
===========================  =========================================================
``[0]``                      k, number of sets per variable (7 in the paper)
``[1]``, ``[2]``             universe low, high (shared by e, ec, dKp, dKi; [-3, 3])
``[3]``                      method: 0 exact centroid, 1 sampled centroid, 2 lookup table
``[4]``                      n: output samples (method 1) or grid points per axis (method 2)
``[HEADER : +4k]``           input sets, Gaussian (centre, sigma): e sets 0..k-1, then ec
``[.. : +6k]``               output sets, triangle (a, b, c): dKp sets 0..k-1, then dKi
``[.. : +2k^2]``             rules: output set index (``-1`` = no rule) for dKp then dKi,
                             each row-major ``[i_ec, i_e]`` (Table II: rows ec, columns e)
``[.. : +2n^2]``             method 2 only: dKp then dKi on the n x n grid, ``[i_e, i_ec]``
===========================  =========================================================

Inference: AND and implication are ``min``, aggregation ``max``, defuzzification the centroid
(paper section 4.2). The exact centroid integrates the piecewise-linear aggregated output
analytically: between the breakpoints of every clipped triangle (vertices and cut points)
each clipped set is linear, and the upper envelope of those lines is walked crossing by
crossing, so the integral has no sampling error. Inputs outside the universe are clipped to
it, as the paper's quantisation does. If no rule fires, the output is the universe's middle.
"""

from __future__ import annotations

import numba
import numpy as np

HEADER = 5
METHOD_EXACT = 0
METHOD_SAMPLED = 1
METHOD_LUT = 2


@numba.njit(cache=True)
def packed_size(k: int, method: int, n: int) -> int:
    """Length of the packed array for k sets (and an n x n table for method 2)."""
    size = HEADER + 4 * k + 6 * k + 2 * k * k
    if method == METHOD_LUT:
        size += 2 * n * n
    return size


@numba.njit(cache=True)
def _clip(x: float, lo: float, hi: float) -> float:
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@numba.njit(cache=True)
def gauss_mf(x: float, centre: float, sigma: float) -> float:
    """Gaussian membership ``exp(-(x - c)^2 / (2 sigma^2))`` (MATLAB gaussmf)."""
    d = (x - centre) / sigma
    return np.exp(-0.5 * d * d)


@numba.njit(cache=True)
def tri_mf(y: float, a: float, b: float, c: float) -> float:
    """Triangular membership with feet a, c and peak b (MATLAB trimf; a == b or b == c allowed)."""
    if y < a or y > c:
        return 0.0
    if y < b:
        return (y - a) / (b - a)
    if y > b:
        return (c - y) / (c - b)
    return 1.0


@numba.njit(cache=True)
def _firing(fis: np.ndarray, x_e: float, x_ec: float, out: int, w: np.ndarray) -> None:
    """Firing strength of each set of output ``out``: max over its rules of min(mu_e, mu_ec)."""
    k = int(fis[0])
    base_in = HEADER
    base_rules = HEADER + 10 * k + out * k * k
    for s in range(k):
        w[s] = 0.0
    for i_ec in range(k):
        mu_ec = gauss_mf(x_ec, fis[base_in + 2 * k + 2 * i_ec], fis[base_in + 2 * k + 2 * i_ec + 1])
        for i_e in range(k):
            s = int(fis[base_rules + i_ec * k + i_e])
            if s < 0:
                continue
            mu_e = gauss_mf(x_e, fis[base_in + 2 * i_e], fis[base_in + 2 * i_e + 1])
            v = mu_e if mu_e < mu_ec else mu_ec
            if v > w[s]:
                w[s] = v


@numba.njit(cache=True)
def _line(fis: np.ndarray, base_out: int, s: int, ws: float, xm: float) -> tuple[float, float]:
    """Value at ``xm`` and slope of the clipped set ``min(ws, tri_s)`` on a piece containing xm."""
    a = fis[base_out + 3 * s]
    b = fis[base_out + 3 * s + 1]
    c = fis[base_out + 3 * s + 2]
    if xm <= a or xm >= c:
        return 0.0, 0.0
    if xm < b:
        v = (xm - a) / (b - a)
        g = 1.0 / (b - a)
    elif xm > b:
        v = (c - xm) / (c - b)
        g = -1.0 / (c - b)
    else:
        v = 1.0
        g = 0.0
    if v >= ws:
        return ws, 0.0
    return v, g


@numba.njit(cache=True)
def _centroid_exact(fis: np.ndarray, out: int, w: np.ndarray, pts: np.ndarray) -> float:
    """Exact centroid of ``max_s min(w_s, tri_s(y))`` over the universe."""
    k = int(fis[0])
    lo = fis[1]
    hi = fis[2]
    base_out = HEADER + 4 * k + out * 3 * k
    npts = 0
    pts[npts] = lo
    npts += 1
    pts[npts] = hi
    npts += 1
    for s in range(k):
        ws = w[s]
        if ws <= 0.0:
            continue
        a = fis[base_out + 3 * s]
        b = fis[base_out + 3 * s + 1]
        c = fis[base_out + 3 * s + 2]
        pts[npts] = a
        pts[npts + 1] = b
        pts[npts + 2] = c
        pts[npts + 3] = a + ws * (b - a)
        pts[npts + 4] = c - ws * (c - b)
        npts += 5
    # clip to the universe, then insertion sort (at most 5k + 2 points)
    for i in range(npts):
        pts[i] = _clip(pts[i], lo, hi)
    for i in range(1, npts):
        v = pts[i]
        j = i - 1
        while j >= 0 and pts[j] > v:
            pts[j + 1] = pts[j]
            j -= 1
        pts[j + 1] = v
    area = 0.0
    moment = 0.0
    for i in range(npts - 1):
        x0 = pts[i]
        x1 = pts[i + 1]
        if x1 <= x0:
            continue
        xm = 0.5 * (x0 + x1)
        # upper envelope of the active lines (and the zero line), walked left to right
        x = x0
        cur_v = 0.0  # value at xm of the current line
        cur_g = 0.0
        best_at_x = 0.0
        for s in range(k):
            if w[s] <= 0.0:
                continue
            v, g = _line(fis, base_out, s, w[s], xm)
            vx = v + g * (x - xm)
            if vx > best_at_x + 1e-15 or (abs(vx - best_at_x) <= 1e-15 and g > cur_g):
                best_at_x = vx
                cur_v = v
                cur_g = g
        while True:
            # earliest line overtaking the current one after x
            x_next = x1
            nxt_v = cur_v
            nxt_g = cur_g
            for s in range(k):
                if w[s] <= 0.0:
                    continue
                v, g = _line(fis, base_out, s, w[s], xm)
                if g <= cur_g:
                    continue
                # cur_v + cur_g (t - xm) = v + g (t - xm)
                t = xm + (cur_v - v) / (g - cur_g)
                if t > x and t < x_next:
                    x_next = t
                    nxt_v = v
                    nxt_g = g
                elif t == x_next and g > nxt_g and t < x1:
                    nxt_v = v
                    nxt_g = g
            m0 = cur_v + cur_g * (x - xm)
            m1 = cur_v + cur_g * (x_next - xm)
            h = x_next - x
            area += 0.5 * (m0 + m1) * h
            moment += h * (x * (2.0 * m0 + m1) + x_next * (m0 + 2.0 * m1)) / 6.0
            if x_next >= x1:
                break
            x = x_next
            cur_v = nxt_v
            cur_g = nxt_g
    if area <= 0.0:
        return 0.5 * (lo + hi)
    return moment / area


@numba.njit(cache=True)
def _centroid_sampled(fis: np.ndarray, out: int, w: np.ndarray, n: int) -> float:
    """MATLAB evalfis-style centroid: ``sum(mu y) / sum(mu)`` over n evenly spaced samples."""
    k = int(fis[0])
    lo = fis[1]
    hi = fis[2]
    base_out = HEADER + 4 * k + out * 3 * k
    num = 0.0
    den = 0.0
    for i in range(n):
        y = lo + (hi - lo) * i / (n - 1)
        mu = 0.0
        for s in range(k):
            if w[s] <= 0.0:
                continue
            o = base_out + 3 * s
            m = tri_mf(y, fis[o], fis[o + 1], fis[o + 2])
            if m > w[s]:
                m = w[s]
            if m > mu:
                mu = m
        num += mu * y
        den += mu
    if den <= 0.0:
        return 0.5 * (lo + hi)
    return num / den


@numba.njit(cache=True)
def fis_infer(fis: np.ndarray, x_e: float, x_ec: float, method: int, n: int) -> tuple[float, float]:
    """(dKp, dKi) by full inference, method 0 (exact) or 1 (n samples); inputs clipped."""
    k = int(fis[0])
    lo = fis[1]
    hi = fis[2]
    x_e = _clip(x_e, lo, hi)
    x_ec = _clip(x_ec, lo, hi)
    w = np.empty(k)
    pts = np.empty(5 * k + 2)
    result = np.empty(2)
    for out in range(2):
        _firing(fis, x_e, x_ec, out, w)
        if method == METHOD_SAMPLED:
            result[out] = _centroid_sampled(fis, out, w, n)
        else:
            result[out] = _centroid_exact(fis, out, w, pts)
    return result[0], result[1]


@numba.njit(cache=True)
def _lut_eval(fis: np.ndarray, x_e: float, x_ec: float) -> tuple[float, float]:
    """Bilinear interpolation in the packed n x n table (method 2)."""
    k = int(fis[0])
    lo = fis[1]
    hi = fis[2]
    n = int(fis[4])
    base = HEADER + 10 * k + 2 * k * k
    step = (hi - lo) / (n - 1)
    fe = (_clip(x_e, lo, hi) - lo) / step
    fc = (_clip(x_ec, lo, hi) - lo) / step
    i = int(fe)
    j = int(fc)
    if i > n - 2:
        i = n - 2
    if j > n - 2:
        j = n - 2
    te = fe - i
    tc = fc - j
    r0 = 0.0
    r1 = 0.0
    for out in range(2):
        o = base + out * n * n
        v00 = fis[o + i * n + j]
        v01 = fis[o + i * n + j + 1]
        v10 = fis[o + (i + 1) * n + j]
        v11 = fis[o + (i + 1) * n + j + 1]
        v = (1.0 - te) * ((1.0 - tc) * v00 + tc * v01) + te * ((1.0 - tc) * v10 + tc * v11)
        if out == 0:
            r0 = v
        else:
            r1 = v
    return r0, r1


@numba.njit(cache=True)
def fis_eval(fis: np.ndarray, x_e: float, x_ec: float) -> tuple[float, float]:
    """(dKp, dKi) for quantised inputs (x_e, x_ec), by the method stored in the packed array."""
    method = int(fis[3])
    if method == METHOD_LUT:
        return _lut_eval(fis, x_e, x_ec)
    return fis_infer(fis, x_e, x_ec, method, int(fis[4]))


@numba.njit(cache=True)
def fill_lut(fis: np.ndarray, n: int, out: np.ndarray) -> None:
    """Exact inference on the universe's n x n grid into ``out[2, n, n]`` (``[o, i_e, i_ec]``)."""
    lo = fis[1]
    hi = fis[2]
    for i in range(n):
        x_e = lo + (hi - lo) * i / (n - 1)
        for j in range(n):
            x_ec = lo + (hi - lo) * j / (n - 1)
            a, b = fis_infer(fis, x_e, x_ec, METHOD_EXACT, 0)
            out[0, i, j] = a
            out[1, i, j] = b
