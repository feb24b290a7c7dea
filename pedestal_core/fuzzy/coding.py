"""Parameter codings of the fuzzy system (paper section 4.2, Eqs. 18-21, Figs. 8-9).

*Feature coding.* Membership functions of one variable from (M, l): ``P = M^l`` (Eq. 19),
vertex ``i`` at ``sign(i) |i / h|^P`` times the universe's half-width, h = (k - 1) / 2
(Eq. 18; Z stays at 0, the others are symmetric). Gaussian inputs sit at those vertices
with ``sigma = (mean gap to the neighbours) / (2 sqrt(2 ln 2))`` (neighbours cross near 0.5);
output triangles run from the previous vertex to the next one (the end sets mirror their one
neighbour). P = 1 reproduces :func:`pedestal_core.fuzzy.system.table_ii_system`'s even sets exactly.

A rule base from (M, l, theta, j), Eqs. 20-21: k "red points" on the line through the origin
at angle theta in the normalised phase plane [-1, 1]^2 (x = e, y = ec), point ``i`` at
``sign(i) |i/h|^P r (cos theta, sin theta)`` with r chosen so the outermost point lies on the
square's edge (this is Eq. 21's L, written without the singularity at theta = 90 deg;
theta in [0, 180) so point +h is always the upper one). Each rule (grid point
``(i_e/h, i_ec/h)``) takes the region of its nearest red point, i.e. the cells between the
perpendicular bisectors of adjacent points; a grid point on a bisector goes to the point
farther from the origin. Regions are filled with NB..PB from the top point down when j = 1,
reversed when j = -1. theta = 45 deg with j = 1 (dKp) and j = -1 (dKi) gives a Table-II-like
rule base (not identical: the paper's table is hand-made).

*Full coding.* Every vertex, width and rule is a variable. Ordering and universe constraints
are built into the decoding: interior centres/peaks are sorted (the outer two sit on the
universe's edges), widths are positive, rules are integer set indices.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from pedestal_core.fuzzy.system import FuzzyError, FuzzySystem

_FWHM = 2.0 * math.sqrt(2.0 * math.log(2.0))


def _check_feature(m: float, l: float, name: str) -> float:
    if not (0.0 < m <= 10.0):
        raise FuzzyError(f"{name}.M = {m} must be in (0, 10] (paper: [0.1, 1])")
    if l not in (-1, 1, -1.0, 1.0):
        raise FuzzyError(f"{name}.l = {l} must be -1 or 1")
    return float(m) ** float(l)


def feature_vertices(
    m: float, l: float, k: int = 7, half_width: float = 3.0
) -> NDArray[np.float64]:
    """Eqs. 18-19: the k vertices of one variable, symmetric about 0, from (M, l)."""
    p = _check_feature(m, l, "membership")
    h = (k - 1) // 2
    i = np.arange(-h, h + 1, dtype=np.float64)
    return np.sign(i) * np.abs(i / h) ** p * half_width


def gaussian_sets_at(vertices: NDArray[np.float64]) -> NDArray[np.float64]:
    """(centre, sigma) per vertex; sigma from the mean gap to the neighbours."""
    gaps = np.diff(vertices)
    left = np.concatenate([gaps[:1], gaps])
    right = np.concatenate([gaps, gaps[-1:]])
    sigma = 0.5 * (left + right) / _FWHM
    return np.stack([vertices, sigma], axis=1)


def triangle_sets_at(vertices: NDArray[np.float64]) -> NDArray[np.float64]:
    """(a, b, c) per vertex: feet at the neighbouring vertices, the end sets mirrored."""
    ext = np.concatenate(
        [[2 * vertices[0] - vertices[1]], vertices, [2 * vertices[-1] - vertices[-2]]]
    )
    return np.stack([ext[:-2], ext[1:-1], ext[2:]], axis=1)


def feature_rules(m: float, l: float, theta_deg: float, j: int, k: int = 7) -> NDArray[np.int64]:
    """Eqs. 20-21: a k x k rule table ``[i_ec, i_e]`` of output set indices."""
    p = _check_feature(m, l, "rules")
    if not (math.isfinite(theta_deg) and 0.0 <= theta_deg < 180.0):
        raise FuzzyError(f"rules.theta_deg = {theta_deg} must be in [0, 180)")
    if j not in (-1, 1):
        raise FuzzyError(f"rules.j = {j} must be -1 or 1")
    h = (k - 1) // 2
    th = math.radians(theta_deg)
    u = np.array([math.cos(th), math.sin(th)])
    r = 1.0 / max(abs(u[0]), abs(u[1]))
    i = np.arange(-h, h + 1, dtype=np.float64)
    s = np.sign(i) * np.abs(i / h) ** p * r
    red = s[:, None] * u[None, :]  # red[i + h] = point i
    grid = np.arange(-h, h + 1, dtype=np.float64) / h
    table = np.empty((k, k), dtype=np.int64)
    for a, y in enumerate(grid):  # a = i_ec
        for b, x in enumerate(grid):  # b = i_e
            d = np.hypot(red[:, 0] - x, red[:, 1] - y)
            near = np.flatnonzero(d <= d.min() + 1e-9)
            idx = int(near[np.argmax(np.abs(i[near]))])  # tie: away from the origin
            # idx = 0 is point -h (bottom), idx = k - 1 point +h (top)
            table[a, b] = (k - 1 - idx) if j == 1 else idx
    return table


def feature_system(
    inputs: tuple[tuple[float, float], tuple[float, float]],
    outputs: tuple[float, float],
    rules: tuple[tuple[float, int], tuple[float, int]],
    k: int = 7,
    universe: tuple[float, float] = (-3.0, 3.0),
) -> FuzzySystem:
    """A system from feature parameters of one axis.

    ``inputs`` = ((M, l) of e, (M, l) of ec); ``outputs`` = (M, l) shared by dKp and dKi: it
    sets both the output triangles' vertices and the red points' spacing of both rule bases;
    ``rules`` = ((theta_deg, j) of dKp, (theta_deg, j) of dKi). With the six gains that is 16
    variables per axis, 32 for both (the count the paper gives for its feature coding).
    """
    lo, hi = universe
    if not math.isclose(lo, -hi):
        raise FuzzyError(f"universe = {universe}: feature coding needs one symmetric about 0")
    half = hi
    ins = np.stack([gaussian_sets_at(feature_vertices(m, l, k, half)) for m, l in inputs])
    out_one = triangle_sets_at(feature_vertices(outputs[0], outputs[1], k, half))
    outs = np.stack([out_one, out_one])
    table = np.stack(
        [feature_rules(outputs[0], outputs[1], th, jj, k) for th, jj in rules]
    )
    return FuzzySystem(ins, outs, table, universe)


# --------------------------------------------------------------------------------------------
# Full coding

SIGMA_BOUNDS = (0.1, 2.0)
"""Gaussian widths a full coding may use (universe units): narrower leaves gaps, wider blurs."""
WIDTH_BOUNDS = (0.1, 3.0)
"""Triangle half-widths (b - a, c - b) a full coding may use (universe units)."""


def full_size(k: int = 7) -> int:
    """Variables of one axis's fuzzy system in full coding (gains not included)."""
    return 2 * ((k - 2) + k) + 2 * ((k - 2) + 2 * k) + 2 * k * k


def full_bounds(
    k: int = 7, universe: tuple[float, float] = (-3.0, 3.0)
) -> list[tuple[float, float]]:
    """Bounds of the full-coding vector, in the order :func:`full_system` reads it."""
    lo, hi = universe
    b: list[tuple[float, float]] = []
    for _ in range(2):
        b += [(lo, hi)] * (k - 2) + [SIGMA_BOUNDS] * k
    for _ in range(2):
        b += [(lo, hi)] * (k - 2) + [WIDTH_BOUNDS] * (2 * k)
    b += [(0.0, float(k - 1))] * (2 * k * k)
    return b


def full_integrality(k: int = 7) -> NDArray[np.bool_]:
    """True for the rule variables (integers), False for the continuous ones."""
    n_cont = full_size(k) - 2 * k * k
    return np.concatenate([np.zeros(n_cont, bool), np.ones(2 * k * k, bool)])


def full_system(
    x: NDArray[np.float64], k: int = 7, universe: tuple[float, float] = (-3.0, 3.0)
) -> FuzzySystem:
    """Decode a full-coding vector: interior centres/peaks sorted, ends on the universe's edges."""
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (full_size(k),):
        raise FuzzyError(f"full coding: {x.shape[0]} values, expected {full_size(k)}")
    lo, hi = universe
    pos = 0

    def take(n: int) -> NDArray[np.float64]:
        nonlocal pos
        out = x[pos : pos + n]
        pos += n
        return out

    ins = []
    for _ in range(2):
        centres = np.concatenate([[lo], np.sort(take(k - 2)), [hi]])
        ins.append(np.stack([centres, np.clip(take(k), *SIGMA_BOUNDS)], axis=1))
    outs = []
    for _ in range(2):
        peaks = np.concatenate([[lo], np.sort(take(k - 2)), [hi]])
        w = np.clip(take(2 * k), *WIDTH_BOUNDS).reshape(k, 2)
        outs.append(np.stack([peaks - w[:, 0], peaks, peaks + w[:, 1]], axis=1))
    rules = np.clip(np.rint(take(2 * k * k)), 0, k - 1).astype(np.int64).reshape(2, k, k)
    return FuzzySystem(np.stack(ins), np.stack(outs), rules, universe)


def full_vector(fs: FuzzySystem) -> NDArray[np.float64]:
    """Encode a system in full coding: the inverse of :func:`full_system` for a system whose end
    sets sit on the universe's edges and whose widths are within the bounds (a missing rule
    becomes Z)."""
    k = fs.k
    lo, hi = fs.universe
    parts: list[NDArray[np.float64]] = []
    for v in range(2):
        parts += [fs.input_sets[v, 1:-1, 0], np.clip(fs.input_sets[v, :, 1], *SIGMA_BOUNDS)]
    for o in range(2):
        tri = fs.output_sets[o]
        widths = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1]], axis=1)
        parts += [np.clip(tri[1:-1, 1], lo, hi), np.clip(widths, *WIDTH_BOUNDS).ravel()]
    rules = np.where(fs.rules < 0, (k - 1) // 2, fs.rules).astype(np.float64)
    parts.append(rules.ravel())
    return np.concatenate(parts)
