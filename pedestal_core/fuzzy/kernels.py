"""Compiled Mamdani inference over one packed float64 array (paper section 4.2, Eq. 16's F[.]).

The simulator's compiled loop, the simulated board and the Python controllers all evaluate a
fuzzy system through :func:`fis_eval`, so they compute identically. A system is packed by
:meth:`pedestal_core.fuzzy.system.FuzzySystem.pack` into one 1-D float64 array:

===========================  =========================================================
slice                        content
===========================  =========================================================
``[0]``                      k, number of sets per variable (7 in the paper)
``[1]``, ``[2]``             universe low, high (shared by e, ec, dKp, dKi; [-3, 3])
``[3]``                      method: 0 exact centroid, 1 sampled centroid, 2 lookup table
``[4]``                      n: output samples (method 1) or grid points per axis (method 2)
``[HEADER : +4k]``           input sets, Gaussian (centre, g = 1 / (sqrt(2) sigma)):
                             e sets 0..k-1, then ec (g spares a division per membership)
``[.. : +6k]``               output sets, triangle (a, b, c): dKp sets 0..k-1, then dKi
``[.. : +2k^2]``             rules: output set index (``-1`` = no rule) for dKp then dKi,
                             each row-major ``[i_ec, i_e]`` (Table II: rows ec, columns e)
``[.. : +2 I(k)]``           the exact centroid's interval tables, dKp then dKi
                             (:func:`fill_intervals`, ``I(k)`` = :func:`interval_size`)
``[.. : +2n^2]``             method 2 only: dKp then dKi on the n x n grid, ``[i_e, i_ec]``
===========================  =========================================================

Inference: AND and implication are ``min``, aggregation ``max``, defuzzification the centroid
(paper section 4.2). The exact centroid is the closed form of the piecewise-linear aggregated
output ``mu(y) = max_s min(w_s, tri_s(y))``. The triangles' vertices do not depend on the
inputs, so they are sorted once, when the system is packed, into static intervals on which
every set is one fixed line ``L_s(y) = p_s y + r_s`` (the *interval table*, at most 3k + 1
intervals, each listing only the sets whose support covers it: two per interval for evenly
spaced sets). Per call, on each static interval, the cut points ``L_s(y) = w_s`` of its few
lines split it further; on each piece every clipped set is a single line (edge or plateau)
and the upper envelope of those lines is walked crossing by crossing, each linear piece
adding its exact area ``(m0 + m1) h / 2`` and moment ``h (x0 (2 m0 + m1) + x1 (m0 + 2 m1)) / 6``.
No sorting of breakpoints and no sampling happens per call, and the result has no
discretisation error. Inputs outside the universe are clipped to
it, as the paper's quantisation does. If no rule fires, the output is the universe's middle.
"""

from __future__ import annotations

import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

from pedestal_core.jit import kernel

HEADER = 5
METHOD_EXACT = 0
METHOD_SAMPLED = 1
METHOD_LUT = 2
SCRATCH_PER_SET = 6
"""Scratch floats per set that :func:`_centroid_exact` needs (plus 2)."""
W_EPS = 1e-13
"""Output sets firing below this are left out of the exact centroid (they would shift it by
less than about 1e-11); with Gaussian inputs every set fires a little, and skipping the
negligible ones halves the breakpoints."""


IV_X0, IV_X1, IV_COUNT, IV_PAIR, IV_LINES = range(5)
"""Offsets in one static interval's row: its ends, its line count, the pair flag (1: two
complementary edges, see :func:`_pair_integrals`), then (slope, intercept, set) per line."""


@kernel()
def interval_stride(k: int) -> int:
    """Floats per static interval: x0, x1, line count, pair flag, (slope, intercept, set) each."""
    return IV_LINES + 3 * k


IT_HEAD = 3
"""Floats before an interval table's rows: the interval count; the all-pairs flag (1: every
interval is a pair of complementary edges, the case of a partition of triangles, and the
centroid takes the branch-free :func:`_centroid_pairs`; 2: moreover interval i pairs sets
``first + i`` and ``first + i + 1``, sets sorted along the universe, so the firing strengths are
read in order, without looking up their indices); ``first``."""


@kernel()
def interval_size(k: int) -> int:
    """Floats of one output's interval table: count, all-pairs flag, then 3k + 1 intervals."""
    return IT_HEAD + (3 * k + 1) * interval_stride(k)


@kernel()
def packed_size(k: int, method: int, n: int) -> int:
    """Length of the packed array for k sets (and an n x n table for method 2)."""
    size = HEADER + 4 * k + 6 * k + 2 * k * k + 2 * interval_size(k)
    if method == METHOD_LUT:
        size += 2 * n * n
    return size


@kernel(allocates=True)
def fill_intervals(fis: np.ndarray, out: np.ndarray) -> None:
    """The exact centroid's interval tables of both outputs into ``out[2 * interval_size(k)]``.

    Per output: the sorted distinct vertices a, b, c of its triangles, clipped to the
    universe, cut it into static intervals; each interval lists the sets whose support
    covers it with the line the set follows there (rising edge ``(y - a) / (b - a)`` or
    falling edge ``(c - y) / (c - b)``) as (slope, intercept, set index).
    """
    k = int(fis[0])
    lo = fis[1]
    hi = fis[2]
    size = interval_size(k)
    stride = interval_stride(k)
    pts = np.empty(3 * k + 2)
    for o in range(2):
        base_out = HEADER + 4 * k + o * 3 * k
        t = out[o * size : (o + 1) * size]
        t[:] = 0.0
        pts[0] = lo
        pts[1] = hi
        for s in range(k):
            for v in range(3):
                pts[2 + 3 * s + v] = _clip(fis[base_out + 3 * s + v], lo, hi)
        pts.sort()
        n_int = 0
        for i in range(3 * k + 1):
            x0 = pts[i]
            x1 = pts[i + 1]
            if x1 <= x0:
                continue
            xm = 0.5 * (x0 + x1)
            row = IT_HEAD + n_int * stride
            t[row + IV_X0] = x0
            t[row + IV_X1] = x1
            n_l = 0
            for s in range(k):
                a = fis[base_out + 3 * s]
                b = fis[base_out + 3 * s + 1]
                c = fis[base_out + 3 * s + 2]
                if xm <= a or xm >= c:
                    continue  # outside the support: the set is zero here
                if xm < b:
                    slope = 1.0 / (b - a)
                    icpt = -a * slope
                else:
                    slope = -1.0 / (c - b)
                    icpt = -c * slope
                q = row + IV_LINES + 3 * n_l
                t[q] = slope
                t[q + 1] = icpt
                t[q + 2] = s
                n_l += 1
            t[row + IV_COUNT] = n_l
            q = row + IV_LINES
            if n_l == 2 and t[q] > 0.0:  # rising first: store the falling edge first
                for v in range(3):
                    t[q + v], t[q + 3 + v] = t[q + 3 + v], t[q + v]
            if n_l == 2 and t[q] < 0.0 < t[q + 3]:
                # falling 1 -> 0 and rising 0 -> 1 across the whole interval (to rounding)?
                f0, f1 = t[q] * x0 + t[q + 1], t[q] * x1 + t[q + 1]
                r0, r1 = t[q + 3] * x0 + t[q + 4], t[q + 3] * x1 + t[q + 4]
                tol = 1e-12
                if abs(f0 - 1.0) < tol and abs(f1) < tol and abs(r0) < tol and abs(r1 - 1.0) < tol:
                    t[row + IV_PAIR] = 1.0
            n_int += 1
        t[0] = n_int
        all_pairs = 2.0 if n_int > 0 else 0.0
        first = t[IT_HEAD + IV_LINES + 2]
        for i in range(n_int):
            row = IT_HEAD + i * stride
            if t[row + IV_PAIR] == 0.0:
                all_pairs = 0.0
            elif all_pairs == 2.0:
                q = row + IV_LINES
                if t[q + 2] != first + i or t[q + 5] != first + i + 1:
                    all_pairs = 1.0
        t[1] = all_pairs
        t[2] = first


@kernel()
def _clip(x: float, lo: float, hi: float) -> float:
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@kernel()
def gauss_mf(x: float, centre: float, g: float) -> float:
    """Gaussian membership ``exp(-(x - c)^2 / (2 sigma^2)) = exp(-((x - c) g)^2)`` (MATLAB
    gaussmf), ``g = 1 / (sqrt(2) sigma)`` as packed."""
    d = (x - centre) * g
    dd = d * d
    if dd > 30.0:
        return 0.0  # below exp(-30) = 9.4e-14: under W_EPS, a rule firing this low is skipped
    return np.exp(-dd)


STACK_K_MAX = 32
"""At most this many sets per variable (:class:`pedestal_core.fuzzy.system.FuzzySystem`
refuses more): :func:`fis_infer`'s working memory is on the stack (a heap allocation per call
cost a sixth of the whole inference, and the kernels run without numba's runtime,
:mod:`pedestal_core.jit`): 2.6 KB. The paper's systems have 7."""
_STACK_FLOATS = (4 + SCRATCH_PER_SET) * STACK_K_MAX + 2


@intrinsic
def _stack_f64(typingctx, n):  # noqa: ANN001, ANN202 - numba intrinsic signature
    """A float64 array of ``n`` (a compile-time constant) on the calling function's stack,
    without a runtime owner (kernels run without numba's runtime, :mod:`pedestal_core.jit`,
    where ``numba.carray`` on a pointer is refused)."""
    if not isinstance(n, types.IntegerLiteral):
        return None
    size = n.literal_value
    array_type = types.Array(types.float64, 1, "C")

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        item = context.get_value_type(types.float64)
        data = cgutils.alloca_once(builder, item, size=size)
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(item))
        array = context.make_array(array_type)(context, builder)
        populate_array(
            array, data=data, shape=[context.get_constant(types.intp, size)],
            strides=[itemsize], itemsize=itemsize, meminfo=None,
        )
        return array._getvalue()

    return array_type(n), codegen


@kernel()
def tri_mf(y: float, a: float, b: float, c: float) -> float:
    """Triangular membership with feet a, c and peak b (MATLAB trimf; a == b or b == c allowed)."""
    if y < a or y > c:
        return 0.0
    if y < b:
        return (y - a) / (b - a)
    if y > b:
        return (c - y) / (c - b)
    return 1.0


@kernel(inline=True)
def _memberships(
    fis: np.ndarray, x_e: float, x_ec: float, mu_e: np.ndarray, mu_ec: np.ndarray
) -> None:
    """Membership of x_e and x_ec in every input set (2k exponentials per inference)."""
    k = int(fis[0])
    for s in range(k):
        mu_e[s] = gauss_mf(x_e, fis[HEADER + 2 * s], fis[HEADER + 2 * s + 1])
        mu_ec[s] = gauss_mf(x_ec, fis[HEADER + 2 * k + 2 * s], fis[HEADER + 2 * k + 2 * s + 1])


@kernel(inline=True)
def _firing(fis: np.ndarray, mu_e: np.ndarray, mu_ec: np.ndarray, w: np.ndarray) -> None:
    """Firing strength of each output set, max over its rules of min(mu_e, mu_ec): dKp's sets
    in ``w[0:k]``, dKi's in ``w[k:2k]`` (one pass over the rules for both outputs)."""
    k = int(fis[0])
    base = HEADER + 10 * k
    kk = k * k
    for s in range(2 * k):
        w[s] = 0.0
    for i_ec in range(k):
        m_ec = mu_ec[i_ec]
        if m_ec <= W_EPS:
            continue  # every rule of this row fires below W_EPS
        row = base + i_ec * k
        for i_e in range(k):
            m = mu_e[i_e]
            if m <= W_EPS:
                continue
            v = m if m < m_ec else m_ec
            s0 = int(fis[row + i_e])
            s1 = int(fis[row + kk + i_e])
            if s0 >= 0:
                w[s0] = max(w[s0], v)
            if s1 >= 0:
                w[k + s1] = max(w[k + s1], v)


@kernel(inline=True)
def _envelope(
    x0: float, x1: float, lv: np.ndarray, lg: np.ndarray, n_l: int
) -> tuple[float, float]:
    """Area and moment (exact) of the upper envelope of ``n_l`` lines on ``[x0, x1]``; line q
    is ``lv[q] + lg[q] (y - x0)``, all >= 0 there. Walks the envelope crossing by crossing:
    the envelope of lines is convex, so after the line that is highest at x0 (steepest on a
    tie) only steeper lines can take over, each at most once."""
    cur = 0
    for q in range(1, n_l):
        if lv[q] > lv[cur] + 1e-15 or (abs(lv[q] - lv[cur]) <= 1e-15 and lg[q] > lg[cur]):
            cur = q
    area = 0.0
    moment = 0.0
    x = x0
    m0 = lv[cur]
    while True:
        x_next = x1
        nxt = cur
        g_cur = lg[cur]
        v_cur = lv[cur]
        for q in range(n_l):
            g = lg[q]
            if g <= g_cur:
                continue
            t = x0 + (v_cur - lv[q]) / (g - g_cur)  # where line q overtakes the current one
            if t > x and (t < x_next or (t == x_next and g > lg[nxt])):
                x_next = t
                nxt = q
        m1 = v_cur + g_cur * (x_next - x0)
        h = x_next - x
        area += 0.5 * (m0 + m1) * h
        moment += h * (x * (2.0 * m0 + m1) + x_next * (m0 + 2.0 * m1)) / 6.0
        if nxt == cur or x_next >= x1:
            break
        x = x_next
        cur = nxt
        m0 = m1
    return area, moment


_THIRD = 1.0 / 3.0


@kernel(inline=True)
def _pair_integrals(a: float, b: float) -> tuple[float, float]:
    """Area and moment on u in [0, 1] of ``max(min(a, 1 - u), min(b, u))``: a falling and a
    rising edge across the whole interval (neighbouring sets of a partition) clipped at their
    firing strengths a and b, in closed form and without branches (selects only).

    With A = max(a, b), B = min(a, b) and m = min(B, 1/2), the envelope is (for a >= b): A on
    [0, 1 - A], 1 - u on [1 - A, 1 - m], u on [1 - m, max(B, 1 - m)], B on [max(B, 1 - m), 1].
    For a < b it is mirrored (u -> 1 - u): the moment becomes area - moment."""
    big = a if a > b else b
    small = b if a > b else a
    m = small if small < 0.5 else 0.5
    p1 = 1.0 - big
    p2 = 1.0 - m
    p3 = small if small > p2 else p2
    p1s = p1 * p1
    p2s = p2 * p2
    p3s = p3 * p3
    area = big * p1 + (p2 - p1) - 0.5 * (p2s - p1s) + 0.5 * (p3s - p2s) + small * (1.0 - p3)
    moment = (
        0.5 * big * p1s
        + 0.5 * (p2s - p1s)
        + (p3s * p3 - 2.0 * p2s * p2 + p1s * p1) * _THIRD
        + 0.5 * small * (1.0 - p3s)
    )
    moment = area - moment if a < b else moment
    return area, moment


@kernel(inline=True)
def _centroid_pairs(fis: np.ndarray, t: int, n_int: int, stride: int, w: np.ndarray) -> float:
    """Centroid when every static interval is a pair (``all-pairs`` flag): one branch-free
    closed form per interval (:func:`_pair_integrals`)."""
    area = 0.0
    moment = 0.0
    in_order = fis[t + 1] == 2.0
    first = int(fis[t + 2])
    for i in range(n_int):
        row = t + IT_HEAD + i * stride
        x0 = fis[row + IV_X0]
        length = fis[row + IV_X1] - x0
        if in_order:
            wf = w[first + i]
            wr = w[first + i + 1]
        else:
            q = row + IV_LINES
            wf = w[int(fis[q + 2])]
            wr = w[int(fis[q + 5])]
        a_u, m_u = _pair_integrals(wf, wr)
        area += length * a_u
        moment += length * (x0 * a_u + length * m_u)
    if area <= 0.0:
        return 0.5 * (fis[1] + fis[2])
    return moment / area


@kernel(inline=True)
def _centroid_exact(fis: np.ndarray, out: int, w: np.ndarray, scratch: np.ndarray) -> float:
    """Exact centroid of ``max_s min(w_s, tri_s(y))`` over the universe (module docstring):
    the sum of every static interval's exact area and moment, closed form for a pair of
    complementary edges (:func:`_pair_integrals`), else :func:`_interval_integrals`. Inlined
    into its callers, with the all-pairs case (:func:`_centroid_pairs`): a call per centroid
    cost as much as the pairs' arithmetic."""
    k = int(fis[0])
    stride = IV_LINES + 3 * k
    t = HEADER + 10 * k + 2 * k * k + out * (IT_HEAD + (3 * k + 1) * stride)
    n_int = int(fis[t])
    if fis[t + 1] != 0.0:
        return _centroid_pairs(fis, t, n_int, stride, w)
    return _centroid_general(fis, t, n_int, stride, w, scratch)


@kernel()
def _centroid_general(
    fis: np.ndarray, t: int, n_int: int, stride: int, w: np.ndarray, scratch: np.ndarray
) -> float:
    """:func:`_centroid_exact` for interval tables that are not all pairs."""
    area = 0.0
    moment = 0.0
    for i in range(n_int):
        row = t + IT_HEAD + i * stride
        x0 = fis[row + IV_X0]
        x1 = fis[row + IV_X1]
        if fis[row + IV_PAIR] != 0.0:
            q = row + IV_LINES
            wf = w[int(fis[q + 2])]
            wr = w[int(fis[q + 5])]
            if wf == 0.0 and wr == 0.0:
                continue  # neither set fires: nothing on this interval
            a_u, m_u = _pair_integrals(wf, wr)
            length = x1 - x0
            area += length * a_u
            moment += length * (x0 * a_u + length * m_u)
        else:
            a_i, m_i = _interval_integrals(fis, row, w, scratch)
            area += a_i
            moment += m_i
    if area <= 0.0:
        return 0.5 * (fis[1] + fis[2])
    return moment / area


@kernel()
def _interval_integrals(
    fis: np.ndarray, row: int, w: np.ndarray, scratch: np.ndarray
) -> tuple[float, float]:
    """Exact area and moment of the aggregate on one static interval of any shape.

    The cut points ``L_s(y) = w_s`` of its lines split it into pieces on which every clipped
    set is one line; the upper envelope of those is integrated piece by piece. ``scratch``
    holds at least SCRATCH_PER_SET k + 2 floats.
    """
    k = int(fis[0])
    sl = scratch[0:k]
    ic = scratch[k : 2 * k]
    wa = scratch[2 * k : 3 * k]
    lv = scratch[3 * k : 4 * k]
    lg = scratch[4 * k : 5 * k]
    cuts = scratch[5 * k : 6 * k + 2]
    area = 0.0
    moment = 0.0
    x0 = fis[row + IV_X0]
    x1 = fis[row + IV_X1]
    n_all = int(fis[row + IV_COUNT])
    n_l = 0
    n_c = 1
    cuts[0] = x0
    for j in range(n_all):
        q = row + IV_LINES + 3 * j
        ws = w[int(fis[q + 2])]
        if ws <= W_EPS:
            continue
        p = fis[q]
        r = fis[q + 1]
        sl[n_l] = p
        ic[n_l] = r
        wa[n_l] = ws
        n_l += 1
        y = (ws - r) / p  # where the line reaches its firing strength
        if x0 < y < x1:
            c = n_c  # insertion into the sorted cut points
            while c > 1 and cuts[c - 1] > y:
                cuts[c] = cuts[c - 1]
                c -= 1
            cuts[c] = y
            n_c += 1
    if n_l == 0:
        return 0.0, 0.0
    cuts[n_c] = x1
    for c in range(n_c):
        u0 = cuts[c]
        u1 = cuts[c + 1]
        if u1 <= u0:
            continue
        um = 0.5 * (u0 + u1)
        for q in range(n_l):  # each clipped set is one line on [u0, u1]
            if sl[q] * um + ic[q] >= wa[q]:
                lv[q] = wa[q]
                lg[q] = 0.0
            else:
                lv[q] = sl[q] * u0 + ic[q]
                lg[q] = sl[q]
        h = u1 - u0
        if n_l <= 2:
            # one or two lines (every interval of evenly spaced sets): closed form
            a0 = lv[0]
            a1 = lv[0] + lg[0] * h
            if n_l == 1:
                b0 = a0
                b1 = a1
            else:
                b0 = lv[1]
                b1 = lv[1] + lg[1] * h
            d0 = a0 - b0
            d1 = a1 - b1
            if d0 * d1 < 0.0:  # the lines cross inside: two trapezoids
                x = u0 + h * d0 / (d0 - d1)
                m0 = a0 if d0 > 0.0 else b0
                m1 = a1 if d1 > 0.0 else b1
                mx = a0 + lg[0] * (x - u0)
                hx = x - u0
                area += 0.5 * (m0 + mx) * hx
                moment += hx * (u0 * (2.0 * m0 + mx) + x * (m0 + 2.0 * mx)) / 6.0
                hx = u1 - x
                area += 0.5 * (mx + m1) * hx
                moment += hx * (x * (2.0 * mx + m1) + u1 * (mx + 2.0 * m1)) / 6.0
            else:
                m0 = a0 if a0 > b0 else b0
                m1 = a1 if a1 > b1 else b1
                area += 0.5 * (m0 + m1) * h
                moment += h * (u0 * (2.0 * m0 + m1) + u1 * (m0 + 2.0 * m1)) / 6.0
        else:
            a_c, m_c = _envelope(u0, u1, lv, lg, n_l)
            area += a_c
            moment += m_c
    return area, moment


@kernel()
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


@kernel(inline=True)
def fis_infer(fis: np.ndarray, x_e: float, x_ec: float, method: int, n: int) -> tuple[float, float]:
    """(dKp, dKi) by full inference, method 0 (exact) or 1 (n samples); inputs clipped."""
    k = int(fis[0])
    lo = fis[1]
    hi = fis[2]
    x_e = _clip(x_e, lo, hi)
    x_ec = _clip(x_ec, lo, hi)
    buf: np.ndarray = _stack_f64(_STACK_FLOATS)  # type: ignore[call-arg]
    mu_e = buf[0:k]
    mu_ec = buf[k : 2 * k]
    w = buf[2 * k : 4 * k]
    scratch = buf[4 * k :]
    _memberships(fis, x_e, x_ec, mu_e, mu_ec)
    _firing(fis, mu_e, mu_ec, w)
    if method == METHOD_SAMPLED:
        return _centroid_sampled(fis, 0, w[:k], n), _centroid_sampled(fis, 1, w[k:], n)
    return _centroid_exact(fis, 0, w[:k], scratch), _centroid_exact(fis, 1, w[k:], scratch)


@kernel()
def _lut_eval(fis: np.ndarray, x_e: float, x_ec: float) -> tuple[float, float]:
    """Bilinear interpolation in the packed n x n table (method 2)."""
    k = int(fis[0])
    lo = fis[1]
    hi = fis[2]
    n = int(fis[4])
    base = HEADER + 10 * k + 2 * k * k + 2 * interval_size(k)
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


@kernel()
def fis_eval(fis: np.ndarray, x_e: float, x_ec: float) -> tuple[float, float]:
    """(dKp, dKi) for quantised inputs (x_e, x_ec), by the method stored in the packed array.

    A call, not inlined into its callers: inlined, the inference was compiled again inside
    each axis of every kernel that runs the outer loop (a fresh checkout's kernels took 96-121
    s of CPU to compile, 36-38 s as a call), and the call costs nothing measurable here (0.49
    us per evaluation inside a compiled loop either way; 60 s of Eq. 25 simulated in 34-36
    ms either way)."""
    method = int(fis[3])
    if method == METHOD_LUT:
        return _lut_eval(fis, x_e, x_ec)
    return fis_infer(fis, x_e, x_ec, method, int(fis[4]))


@kernel(nogil=True, allocates=True)
def fill_lut(fis: np.ndarray, n: int, out: np.ndarray) -> None:
    """Exact inference on the universe's n x n grid into ``out[2, n, n]`` (``[o, i_e, i_ec]``).
    Releases the GIL (``nogil``): the service builds tables in a worker thread beside its
    event loop."""
    k = int(fis[0])
    lo = fis[1]
    hi = fis[2]
    mu = np.empty((n, 2 * k))
    for i in range(n):
        x = lo + (hi - lo) * i / (n - 1)
        _memberships(fis, x, x, mu[i, :k], mu[i, k:])
    buf = np.empty((2 + SCRATCH_PER_SET) * k + 2)  # w, then _centroid_exact's scratch
    w = buf[: 2 * k]
    scratch = buf[2 * k :]
    for i in range(n):
        for j in range(n):
            _firing(fis, mu[i, :k], mu[j, k:], w)
            out[0, i, j] = _centroid_exact(fis, 0, w[:k], scratch)
            out[1, i, j] = _centroid_exact(fis, 1, w[k:], scratch)
