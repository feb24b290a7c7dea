"""The fuzzy system of the FPI controller (paper section 4.2, Fig. 7, Table II).

Two inputs (e, ec), two outputs (dKp, dKi), one universe (default [-3, 3]) for all four,
k sets each (default 7: NB NM NS Z PS PM PB). Inputs are Gaussian sets (centre, sigma),
outputs triangles (a, b, c); Mamdani min/min/max with centroid defuzzification. The compiled
inference lives in :mod:`pedestal_core.fuzzy.kernels`; this module holds the data, the
paper's defaults, evaluation from Python, and JSON / MATLAB ``.fis`` I/O. The codings of
Eqs. 18-21 (feature) and full coding live in :mod:`pedestal_core.fuzzy.coding`.

Default sets (Fig. 7 shows their shape, not their numbers; these are MATLAB's defaults for
7 evenly spaced sets on [-3, 3]): Gaussian centres -3..3 step 1 with
sigma = 0.5 / sqrt(2 ln 2) = 0.4247, so neighbours cross at membership 0.5; triangles
(c - 1, c, c + 1) at the same centres (NB and PB are half-triangles inside the universe).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedestal_core.fuzzy import kernels as fk

SET_NAMES_7: tuple[str, ...] = ("NB", "NM", "NS", "Z", "PS", "PM", "PB")
INPUT_NAMES: tuple[str, str] = ("e", "ec")
OUTPUT_NAMES: tuple[str, str] = ("dkp", "dki")
METHODS: dict[str, int] = {
    "exact": fk.METHOD_EXACT, "sampled": fk.METHOD_SAMPLED, "lut": fk.METHOD_LUT,
}
DEFAULT_SAMPLES = 101
"""Output samples of the ``sampled`` centroid (MATLAB evalfis's historical default)."""
DEFAULT_LUT_SIZE = 241
"""Grid points per input axis of the lookup table (step 0.025 on [-3, 3]); its largest error
against the exact inference is about 6e-3 on the Table II system (kinks of min/max), 1.1e-2
with 121 points."""

# Table II exactly as printed: rows ec = NB..PB, columns e = NB..PB.
TABLE_II_DKP: tuple[tuple[str, ...], ...] = (
    ("PB", "PB", "PM", "PM", "PS", "Z", "Z"),
    ("PB", "PB", "PM", "PS", "PS", "Z", "NS"),
    ("PM", "PM", "PM", "PS", "Z", "NS", "NS"),
    ("PM", "PM", "PS", "Z", "NS", "NM", "NM"),
    ("PS", "PS", "Z", "NS", "NS", "NM", "NM"),
    ("PS", "Z", "NS", "NM", "NM", "NM", "NB"),
    ("Z", "Z", "NM", "NM", "NM", "NB", "NB"),
)
TABLE_II_DKI: tuple[tuple[str, ...], ...] = (
    ("NB", "NB", "NM", "NM", "NS", "Z", "Z"),
    ("NB", "NB", "NM", "NS", "NS", "Z", "Z"),
    ("NB", "NM", "NM", "NS", "Z", "PS", "PS"),
    ("NM", "NM", "NS", "Z", "PS", "PM", "PM"),
    ("NS", "NS", "Z", "PS", "PS", "PM", "PB"),
    ("Z", "Z", "PS", "PS", "PM", "PB", "PB"),
    ("Z", "Z", "PS", "PM", "PM", "PB", "PB"),
)


class FuzzyError(ValueError):
    """An invalid fuzzy system or input; the message names the field, the value and the limit."""


def set_names(k: int) -> tuple[str, ...]:
    """Linguistic names of k sets: the paper's seven for k = 7, else N3..N1 Z P1..P3 style."""
    if k == 7:
        return SET_NAMES_7
    h = (k - 1) // 2
    return tuple([f"N{h - i}" for i in range(h)] + ["Z"] + [f"P{i + 1}" for i in range(h)])


def _f64(x: Any, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    try:
        arr = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise FuzzyError(f"{name}: not an array of numbers") from exc
    if arr.shape != shape:
        raise FuzzyError(f"{name}: shape {arr.shape} must be {shape}")
    if not np.isfinite(arr).all():
        raise FuzzyError(f"{name}: {arr[~np.isfinite(arr)].flat[0]} is not a finite number")
    return arr


@dataclass(frozen=True, eq=False)
class FuzzySystem:
    """A 2-input, 2-output Mamdani system.

    ``input_sets[v, s] = (centre, sigma)`` for v in (e, ec); ``output_sets[o, s] = (a, b, c)``
    for o in (dKp, dKi); ``rules[o, i_ec, i_e]`` = output set index or -1 (no rule).
    """

    input_sets: NDArray[np.float64]
    output_sets: NDArray[np.float64]
    rules: NDArray[np.int64]
    universe: tuple[float, float] = (-3.0, 3.0)
    _packed: dict[tuple[int, int], NDArray[np.float64]] = field(
        default_factory=dict, repr=False, compare=False
    )

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickled (a worker process, the motion process): the arrays stay read-only, as
        :meth:`__post_init__` and :meth:`pack` leave them."""
        self.__dict__.update(state)
        for arr in (self.input_sets, self.output_sets, self.rules, *self._packed.values()):
            arr.setflags(write=False)

    def __post_init__(self) -> None:
        lo, hi = (float(u) for u in self.universe)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise FuzzyError(f"universe: {self.universe} must be two finite numbers, low < high")
        object.__setattr__(self, "universe", (lo, hi))
        ins = np.asarray(self.input_sets, dtype=np.float64)
        if ins.ndim != 3 or ins.shape[0] != 2 or ins.shape[2] != 2:
            raise FuzzyError(f"input_sets: shape {ins.shape} must be (2, k, 2)")
        k = ins.shape[1]
        if k < 2:
            raise FuzzyError(f"input_sets: k = {k} sets must be at least 2")
        if k > fk.STACK_K_MAX:
            raise FuzzyError(
                f"input_sets: k = {k} sets; at most {fk.STACK_K_MAX} per variable (the "
                "compiled inference keeps its working memory on the stack)"
            )
        ins = _f64(ins, (2, k, 2), "input_sets")
        outs = _f64(self.output_sets, (2, k, 3), "output_sets")
        try:
            rules = np.array(self.rules, dtype=np.int64)
        except (TypeError, ValueError) as exc:
            raise FuzzyError("rules: not an array of set indices") from exc
        if rules.shape != (2, k, k):
            raise FuzzyError(f"rules: shape {rules.shape} must be (2, {k}, {k})")
        for v in range(2):
            for s in range(k):
                sigma = ins[v, s, 1]
                if not sigma > 0:
                    raise FuzzyError(
                        f"input_sets[{INPUT_NAMES[v]}][{s}].sigma = {sigma} must be > 0"
                    )
        for o in range(2):
            for s in range(k):
                a, b, c = outs[o, s]
                if not (a <= b <= c and a < c):
                    raise FuzzyError(
                        f"output_sets[{OUTPUT_NAMES[o]}][{s}] = ({a}, {b}, {c}) must satisfy "
                        "a <= b <= c with a < c"
                    )
        bad = (rules < -1) | (rules >= k)
        if bad.any():
            o, i, j = (int(x) for x in np.argwhere(bad)[0])
            raise FuzzyError(
                f"rules[{OUTPUT_NAMES[o]}][ec={i}][e={j}] = {rules[o, i, j]} "
                f"must be in [-1, {k - 1}]"
            )
        for arr in (ins, outs, rules):
            arr.setflags(write=False)
        object.__setattr__(self, "input_sets", ins)
        object.__setattr__(self, "output_sets", outs)
        object.__setattr__(self, "rules", rules)

    @property
    def k(self) -> int:
        return int(self.input_sets.shape[1])

    def pack(self, method: str = "exact", n: int | None = None) -> NDArray[np.float64]:
        """The packed float64 array the compiled kernels take (layout: :mod:`.kernels`).

        ``method``: "exact" (analytic centroid), "sampled" (n output samples, default 101) or
        "lut" (n x n table with bilinear interpolation, default 121). Cached per (method, n).
        """
        if method not in METHODS:
            raise FuzzyError(f"method: {method!r} must be one of {sorted(METHODS)}")
        m = METHODS[method]
        if n is None:
            n = DEFAULT_LUT_SIZE if m == fk.METHOD_LUT else DEFAULT_SAMPLES
        if m != fk.METHOD_EXACT and not (isinstance(n, int) and 2 <= n <= 4001):
            raise FuzzyError(f"n: {n!r} must be an integer in [2, 4001]")
        if m == fk.METHOD_EXACT:
            n = 0
        key = (m, n)
        if key not in self._packed:
            k = self.k
            head = [float(k), self.universe[0], self.universe[1], float(m), float(n)]
            body = np.concatenate(
                [
                    np.asarray(head),
                    _packed_input_sets(self.input_sets).ravel(),
                    self.output_sets.ravel(),
                    self.rules.astype(np.float64).ravel(),
                    np.zeros(2 * fk.interval_size(k)),
                ]
            )
            fk.fill_intervals(body, body[len(body) - 2 * fk.interval_size(k) :])
            # read-only before the table is filled from it: the kernels then see one kind of
            # array wherever they run (each kind is compiled apart, tens of seconds on a fresh
            # checkout)
            body.setflags(write=False)
            if m == fk.METHOD_LUT:
                table = np.empty((2, n, n))
                fk.fill_lut(body, n, table)
                body = np.concatenate([body, table.ravel()])
            body.setflags(write=False)
            self._packed[key] = body
        return self._packed[key]

    def evaluate(
        self, e: float, ec: float, method: str = "exact", n: int | None = None
    ) -> tuple[float, float]:
        """Crisp (dKp, dKi) for quantised inputs; outside the universe clipped, NaN refused."""
        for name, x in (("e", e), ("ec", ec)):
            if not isinstance(x, (int, float, np.floating, np.integer)) or math.isnan(x):
                raise FuzzyError(f"{name} = {x!r} is not a number")
        return fk.fis_eval(self.pack(method, n), float(e), float(ec))


def _packed_input_sets(input_sets: NDArray[np.float64]) -> NDArray[np.float64]:
    """Input sets as the kernels take them: (centre, 1 / (sqrt(2) sigma))."""
    out = input_sets.copy()
    out[..., 1] = 1.0 / (math.sqrt(2.0) * input_sets[..., 1])
    return out


def _names_to_indices(table: tuple[tuple[str, ...], ...]) -> list[list[int]]:
    return [[SET_NAMES_7.index(name) for name in row] for row in table]


TABLE_II_RULES: NDArray[np.int64] = np.array(
    [_names_to_indices(TABLE_II_DKP), _names_to_indices(TABLE_II_DKI)], dtype=np.int64
)
"""Table II as indices: ``TABLE_II_RULES[o, i_ec, i_e]``, o = 0 dKp, 1 dKi."""


def even_input_sets(
    k: int = 7, universe: tuple[float, float] = (-3.0, 3.0)
) -> NDArray[np.float64]:
    """k Gaussian sets evenly spaced on the universe, neighbours crossing at 0.5 (both inputs)."""
    lo, hi = universe
    centres = np.linspace(lo, hi, k)
    sigma = (hi - lo) / (k - 1) / 2.0 / math.sqrt(2.0 * math.log(2.0))
    one = np.stack([centres, np.full(k, sigma)], axis=1)
    return np.stack([one, one])


def even_output_sets(
    k: int = 7, universe: tuple[float, float] = (-3.0, 3.0)
) -> NDArray[np.float64]:
    """k triangles (c - step, c, c + step) evenly spaced on the universe (both outputs)."""
    lo, hi = universe
    centres = np.linspace(lo, hi, k)
    step = (hi - lo) / (k - 1)
    one = np.stack([centres - step, centres, centres + step], axis=1)
    return np.stack([one, one])


def table_ii_system() -> FuzzySystem:
    """The paper's untuned system: evenly spaced default sets and Table II's rules."""
    return FuzzySystem(even_input_sets(), even_output_sets(), TABLE_II_RULES.copy())


# --------------------------------------------------------------------------------------------
# JSON (a plain dict) and MATLAB .fis text


def system_to_dict(fs: FuzzySystem) -> dict[str, Any]:
    """The whole system as JSON-ready data: sets with their parameters and both rule tables."""
    names = set_names(fs.k)

    def rule_table(o: int) -> list[list[str | None]]:
        return [[names[s] if s >= 0 else None for s in row] for row in fs.rules[o].tolist()]

    return {
        "type": "mamdani",
        "and": "min",
        "implication": "min",
        "aggregation": "max",
        "defuzzification": "centroid",
        "universe": list(fs.universe),
        "sets": list(names),
        "inputs": {
            INPUT_NAMES[v]: [
                {"name": names[s], "type": "gaussmf", "centre": float(c), "sigma": float(sg)}
                for s, (c, sg) in enumerate(fs.input_sets[v].tolist())
            ]
            for v in range(2)
        },
        "outputs": {
            OUTPUT_NAMES[o]: [
                {"name": names[s], "type": "trimf", "a": a, "b": b, "c": c}
                for s, (a, b, c) in enumerate(fs.output_sets[o].tolist())
            ]
            for o in range(2)
        },
        "rules_layout": "rules[output][i_ec][i_e]: rows ec, columns e, as in Table II",
        "rules": {OUTPUT_NAMES[o]: rule_table(o) for o in range(2)},
    }


def system_from_dict(data: dict[str, Any]) -> FuzzySystem:
    """Inverse of :func:`system_to_dict`; every missing or wrong field is named in the error."""
    try:
        names = list(data["sets"])
        k = len(names)
        ins = [
            [[d["centre"], d["sigma"]] for d in data["inputs"][INPUT_NAMES[v]]] for v in range(2)
        ]
        outs = [
            [[d["a"], d["b"], d["c"]] for d in data["outputs"][OUTPUT_NAMES[o]]] for o in range(2)
        ]
        rules = []
        for o in range(2):
            table = data["rules"][OUTPUT_NAMES[o]]
            rows = []
            for i, row in enumerate(table):
                cells = []
                for j, cell in enumerate(row):
                    if cell is None:
                        cells.append(-1)
                    elif cell in names:
                        cells.append(names.index(cell))
                    else:
                        raise FuzzyError(
                            f"rules.{OUTPUT_NAMES[o]}[{i}][{j}] = {cell!r} is not one of {names}"
                        )
                rows.append(cells)
            rules.append(rows)
        universe = tuple(data.get("universe", (-3.0, 3.0)))
    except KeyError as exc:
        raise FuzzyError(f"fuzzy system: missing field {exc.args[0]!r}") from exc
    except TypeError as exc:
        raise FuzzyError(f"fuzzy system: malformed ({exc})") from exc
    if len(universe) != 2:
        raise FuzzyError(f"universe: {list(universe)} must be [low, high]")
    for kind, value in (("and", "min"), ("implication", "min"), ("aggregation", "max"),
                        ("defuzzification", "centroid"), ("type", "mamdani")):
        if data.get(kind, value) != value:
            raise FuzzyError(f"{kind} = {data[kind]!r}: only {value!r} is supported")
    if any(len(x) != k for x in ins + outs):
        raise FuzzyError(f"inputs/outputs: every variable must have {k} sets (one per name)")
    return FuzzySystem(np.array(ins), np.array(outs), np.array(rules), (universe[0], universe[1]))


def _num(x: float) -> str:
    return repr(float(x))


def system_to_fis(fs: FuzzySystem, name: str = "pedestal_fpi") -> str:
    """MATLAB Fuzzy Logic Toolbox ``.fis`` text (readfis/writefis format, Version 2.0)."""
    names = set_names(fs.k)
    lo, hi = fs.universe
    n_rules = int(np.sum((fs.rules[0] >= 0) | (fs.rules[1] >= 0)))
    lines = [
        "[System]",
        f"Name='{name}'",
        "Type='mamdani'",
        "Version=2.0",
        "NumInputs=2",
        "NumOutputs=2",
        f"NumRules={n_rules}",
        "AndMethod='min'",
        "OrMethod='max'",
        "ImpMethod='min'",
        "AggMethod='max'",
        "DefuzzMethod='centroid'",
        "",
    ]
    for v in range(2):
        lines += [f"[Input{v + 1}]", f"Name='{INPUT_NAMES[v]}'", f"Range=[{_num(lo)} {_num(hi)}]",
                  f"NumMFs={fs.k}"]
        for s, (c, sg) in enumerate(fs.input_sets[v].tolist()):
            lines.append(f"MF{s + 1}='{names[s]}':'gaussmf',[{_num(sg)} {_num(c)}]")
        lines.append("")
    for o in range(2):
        lines += [f"[Output{o + 1}]", f"Name='{OUTPUT_NAMES[o]}'",
                  f"Range=[{_num(lo)} {_num(hi)}]", f"NumMFs={fs.k}"]
        for s, (a, b, c) in enumerate(fs.output_sets[o].tolist()):
            lines.append(f"MF{s + 1}='{names[s]}':'trimf',[{_num(a)} {_num(b)} {_num(c)}]")
        lines.append("")
    lines.append("[Rules]")
    for i_ec in range(fs.k):
        for i_e in range(fs.k):
            o1, o2 = int(fs.rules[0, i_ec, i_e]) + 1, int(fs.rules[1, i_ec, i_e]) + 1
            if o1 or o2:
                lines.append(f"{i_e + 1} {i_ec + 1}, {o1} {o2} (1) : 1")
    return "\n".join(lines) + "\n"


def _fis_sections(text: str) -> dict[str, dict[str, str] | list[str]]:
    sections: dict[str, dict[str, str] | list[str]] = {}
    current: str | None = None
    for raw in text.splitlines():
        line = raw.split("%", 1)[0].strip()
        if not line:
            continue
        if line.startswith("[") and line.endswith("]"):
            current = line[1:-1]
            sections[current] = [] if current == "Rules" else {}
            continue
        if current is None:
            raise FuzzyError(f".fis: line {raw!r} is outside any [Section]")
        body = sections[current]
        if isinstance(body, list):
            body.append(line)
        else:
            key, sep, value = line.partition("=")
            if not sep:
                raise FuzzyError(f".fis [{current}]: line {raw!r} is not key=value")
            body[key.strip()] = value.strip()
    return sections


def _fis_numbers(text: str, where: str) -> list[float]:
    inner = text.strip().lstrip("[").rstrip("]")
    try:
        return [float(x) for x in inner.replace(",", " ").split()]
    except ValueError as exc:
        raise FuzzyError(f".fis {where}: {text!r} is not a list of numbers") from exc


def system_from_fis(text: str) -> FuzzySystem:
    """Parse MATLAB ``.fis`` text of a 2-input, 2-output min/max Mamdani centroid system."""
    sec = _fis_sections(text)
    system = sec.get("System")
    if not isinstance(system, dict):
        raise FuzzyError(".fis: no [System] section")
    expected = {"Type": "mamdani", "NumInputs": "2", "NumOutputs": "2", "AndMethod": "min",
                "ImpMethod": "min", "AggMethod": "max", "DefuzzMethod": "centroid"}
    for key, value in expected.items():
        got = system.get(key, "").strip("'")
        if got != value:
            raise FuzzyError(f".fis [System] {key} = {got!r}: only {value!r} is supported")
    ranges = []
    params: list[list[list[float]]] = []
    names: list[str] = []
    for section, mf_type, n_par in (("Input1", "gaussmf", 2), ("Input2", "gaussmf", 2),
                                    ("Output1", "trimf", 3), ("Output2", "trimf", 3)):
        body = sec.get(section)
        if not isinstance(body, dict):
            raise FuzzyError(f".fis: no [{section}] section")
        ranges.append(tuple(_fis_numbers(body.get("Range", ""), f"[{section}] Range")))
        n_mfs = int(body.get("NumMFs", "0"))
        sets = []
        for s in range(n_mfs):
            spec = body.get(f"MF{s + 1}")
            if spec is None:
                raise FuzzyError(f".fis [{section}]: MF{s + 1} missing (NumMFs={n_mfs})")
            label, _, rest = spec.partition(":")
            kind, _, nums = rest.partition(",")
            if kind.strip("'") != mf_type:
                raise FuzzyError(
                    f".fis [{section}] MF{s + 1} type {kind.strip(chr(39))!r}: must be {mf_type}"
                )
            values = _fis_numbers(nums, f"[{section}] MF{s + 1}")
            if len(values) != n_par:
                raise FuzzyError(f".fis [{section}] MF{s + 1}: {n_par} parameters expected")
            sets.append([values[1], values[0]] if mf_type == "gaussmf" else values)
            if section == "Input1":
                names.append(label.strip("'"))
        params.append(sets)
    if any(r != ranges[0] for r in ranges) or len(ranges[0]) != 2:
        raise FuzzyError(f".fis: all four ranges must be equal, got {ranges}")
    k = len(params[0])
    if any(len(p) != k for p in params):
        raise FuzzyError(f".fis: every variable must have NumMFs = {k}")
    rules = np.full((2, k, k), -1, dtype=np.int64)
    for line in sec.get("Rules", []):
        head, _, conn = line.partition(":")
        ante_cons, _, weight = head.partition("(")
        ante, _, cons = ante_cons.partition(",")
        try:
            i_e, i_ec = (int(x) for x in ante.split())
            o1, o2 = (int(x) for x in cons.split())
            w = float(weight.rstrip(") "))
            c = int(conn)
        except ValueError as exc:
            raise FuzzyError(f".fis [Rules]: cannot parse {line!r}") from exc
        if w != 1.0 or c != 1 or min(i_e, i_ec, o1, o2) < 0 or min(i_e, i_ec) == 0:
            raise FuzzyError(
                f".fis [Rules] {line!r}: only AND rules of weight 1 on both inputs, no NOT"
            )
        if max(i_e, i_ec, o1, o2) > k:
            raise FuzzyError(f".fis [Rules] {line!r}: set index above NumMFs = {k}")
        for o, val in ((0, o1), (1, o2)):
            if val:
                rules[o, i_ec - 1, i_e - 1] = val - 1
    return FuzzySystem(np.array(params[:2]), np.array(params[2:]), rules, ranges[0])
