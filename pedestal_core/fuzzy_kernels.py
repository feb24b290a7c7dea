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
SCRATCH_PER_SET = 13
"""Scratch floats per set that :func:`_centroid_exact` needs (plus 2)."""
W_EPS = 1e-13
"""Output sets firing below this are left out of the exact centroid (they would shift it by
less than about 1e-11); with Gaussian inputs every set fires a little, and skipping the
negligible ones halves the breakpoints."""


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
    if d > 9.0 or d < -9.0:
        return 0.0  # below 2.6e-18, far under W_EPS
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
def _memberships(
    fis: np.ndarray, x_e: float, x_ec: float, mu_e: np.ndarray, mu_ec: np.ndarray
) -> None:
    """Membership of x_e and x_ec in every input set (2k exponentials per inference)."""
    k = int(fis[0])
    for s in range(k):
        mu_e[s] = gauss_mf(x_e, fis[HEADER + 2 * s], fis[HEADER + 2 * s + 1])
        mu_ec[s] = gauss_mf(x_ec, fis[HEADER + 2 * k + 2 * s], fis[HEADER + 2 * k + 2 * s + 1])


@numba.njit(cache=True)
def _firing(
    fis: np.ndarray, mu_e: np.ndarray, mu_ec: np.ndarray, out: int, w: np.ndarray
) -> None:
    """Firing strength of each set of output ``out``: max over its rules of min(mu_e, mu_ec)."""
    k = int(fis[0])
    base_rules = HEADER + 10 * k + out * k * k
    for s in range(k):
        w[s] = 0.0
    for i_ec in range(k):
        m_ec = mu_ec[i_ec]
        if m_ec <= W_EPS:
            continue  # every rule of this row fires below W_EPS
        for i_e in range(k):
            if mu_e[i_e] <= W_EPS:
                continue
            s = int(fis[base_rules + i_ec * k + i_e])
            if s < 0:
                continue
            v = mu_e[i_e] if mu_e[i_e] < m_ec else m_ec
            if v > w[s]:
                w[s] = v


@numba.njit(cache=True)
def _centroid_exact(fis: np.ndarray, out: int, w: np.ndarray, scratch: np.ndarray) -> float:
    """Exact centroid of ``max_s min(w_s, tri_s(y))`` over the universe.

    ``scratch`` holds at least SCRATCH_PER_SET k + 2 floats: breakpoints, the lines of one
    interval, and per active set its triangle, reciprocal edge widths and firing strength.
    """
    k = int(fis[0])
    lo = fis[1]
    hi = fis[2]
    base_out = HEADER + 4 * k + out * 3 * k
    pts = scratch
    lv = scratch[5 * k + 2 : 6 * k + 2]
    lg = scratch[6 * k + 2 : 7 * k + 2]
    ta = scratch[7 * k + 2 : 8 * k + 2]
    tb = scratch[8 * k + 2 : 9 * k + 2]
    tc = scratch[9 * k + 2 : 10 * k + 2]
    rise = scratch[10 * k + 2 : 11 * k + 2]
    fall = scratch[11 * k + 2 : 12 * k + 2]
    wa = scratch[12 * k + 2 : 13 * k + 2]
    npts = 2
    pts[0] = lo
    pts[1] = hi
    n_act = 0
    for s in range(k):
        ws = w[s]
        if ws <= W_EPS:
            continue
        a = fis[base_out + 3 * s]
        b = fis[base_out + 3 * s + 1]
        c = fis[base_out + 3 * s + 2]
        ta[n_act] = a
        tb[n_act] = b
        tc[n_act] = c
        rise[n_act] = 1.0 / (b - a) if b > a else 0.0  # unused when b == a: xm < b never holds
        fall[n_act] = 1.0 / (c - b) if c > b else 0.0
        wa[n_act] = ws
        n_act += 1
        pts[npts] = _clip(a, lo, hi)
        pts[npts + 1] = _clip(b, lo, hi)
        pts[npts + 2] = _clip(c, lo, hi)
        pts[npts + 3] = _clip(a + ws * (b - a), lo, hi)
        pts[npts + 4] = _clip(c - ws * (c - b), lo, hi)
        npts += 5
    for i in range(1, npts):  # insertion sort, at most 5k + 2 points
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
        # every active clipped set is one line on [x0, x1]; walk their upper envelope
        cur = -1
        cur_v = 0.0  # the zero line: mu >= 0 everywhere
        cur_g = 0.0
        best = 0.0
        n_l = 0
        for q in range(n_act):
            a = ta[q]
            c = tc[q]
            if xm <= a or xm >= c:
                continue  # outside this set's support: the zero line
            b = tb[q]
            if xm < b:
                v = (xm - a) * rise[q]
                g = rise[q]
            elif xm > b:
                v = (c - xm) * fall[q]
                g = -fall[q]
            else:
                v = 1.0
                g = 0.0
            if v >= wa[q]:  # on the plateau of the clipped set
                v = wa[q]
                g = 0.0
            lv[n_l] = v
            lg[n_l] = g
            vx = v + g * (x0 - xm)
            if vx > best + 1e-15 or (abs(vx - best) <= 1e-15 and g > cur_g):
                best = vx
                cur = n_l
                cur_v = v
                cur_g = g
            n_l += 1
        x = x0
        while True:
            x_next = x1
            nxt = cur
            for q in range(n_l):
                g = lg[q]
                if g <= cur_g:
                    continue
                t = xm + (cur_v - lv[q]) / (g - cur_g)  # where line q overtakes the current one
                if t > x and (t < x_next or (t == x_next and nxt >= 0 and g > lg[nxt])):
                    x_next = t
                    nxt = q
            m0 = cur_v + cur_g * (x - xm)
            m1 = cur_v + cur_g * (x_next - xm)
            h = x_next - x
            area += 0.5 * (m0 + m1) * h
            moment += h * (x * (2.0 * m0 + m1) + x_next * (m0 + 2.0 * m1)) / 6.0
            if x_next >= x1 or nxt == cur:
                break
            x = x_next
            cur = nxt
            cur_v = lv[cur]
            cur_g = lg[cur]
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
    buf = np.empty((3 + SCRATCH_PER_SET) * k + 2)
    mu_e = buf[0:k]
    mu_ec = buf[k : 2 * k]
    w = buf[2 * k : 3 * k]
    scratch = buf[3 * k :]
    _memberships(fis, x_e, x_ec, mu_e, mu_ec)
    r0 = 0.0
    r1 = 0.0
    for out in range(2):
        _firing(fis, mu_e, mu_ec, out, w)
        if method == METHOD_SAMPLED:
            r = _centroid_sampled(fis, out, w, n)
        else:
            r = _centroid_exact(fis, out, w, scratch)
        if out == 0:
            r0 = r
        else:
            r1 = r
    return r0, r1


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
    k = int(fis[0])
    lo = fis[1]
    hi = fis[2]
    mu = np.empty((n, 2 * k))
    for i in range(n):
        x = lo + (hi - lo) * i / (n - 1)
        _memberships(fis, x, x, mu[i, :k], mu[i, k:])
    buf = np.empty((1 + SCRATCH_PER_SET) * k + 2)  # w, then _centroid_exact's scratch
    w = buf[:k]
    scratch = buf[k:]
    for i in range(n):
        for j in range(n):
            for o in range(2):
                _firing(fis, mu[i, :k], mu[j, k:], o, w)
                out[o, i, j] = _centroid_exact(fis, o, w, scratch)
