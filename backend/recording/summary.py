"""A session's summary, accumulated batch by batch so an hour-long run never sits in memory.

Per axis (pitch, azimuth): ITAE, ``J = integral of t |e(t)| dt`` (paper Eq. 23, computed by
``pedestal_core.itae`` with the simulator's discretisation) with ``t`` counted from the
session's first sample, and the error band ``[min, max]`` of the signed tracking error
(desired minus actual), as ``pedestal simulate`` reports it, plus the RMS error.

What "actual" is, with the names of ``pedestal_core.simulate``'s two scores: ``measured``, the
pose the control loop computed from the board's encoder readings (Eq. 10, the paper's score,
Table VI), and ``true``, the pose behind the tooth gap, which only a simulated board knows
(its ``*_true_*`` columns). ``scores = {"measured": {axis: ...}, "true": {axis: ...}}``,
``true`` only where some sample has it (a real board's session has ``measured`` alone);
``axes`` holds the measured numbers again, kept for readers of earlier summaries. Only samples
that have a target (a non-NULL error) count; a stretch without a target breaks the ITAE sum
rather than bridging it. Also: duration, sample count, the modes seen and every distinct fault
with the loop time it first appeared.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from backend.recording.columns import INDEX, Sample
from pedestal_core.itae import error_band, itae

AXES: tuple[str, ...] = ("pitch", "azimuth")
_T = INDEX["t_s"]
_ERR = {"pitch": INDEX["pitch_error_deg"], "azimuth": INDEX["azimuth_error_deg"]}
_ERR_TRUE = {"pitch": INDEX["pitch_error_true_deg"], "azimuth": INDEX["azimuth_error_true_deg"]}
_MODE = INDEX["mode"]
_FAULTS = INDEX["faults"]


class _AxisAccumulator:
    """Running ITAE and error statistics of one axis.

    ``pedestal_core.itae.itae`` is the left rectangle sum whose last interval repeats the one
    before. Batch by batch, each call's provisional last term is held back and replaced by the
    exact one when the next batch extends the run (the last sample is carried over), and
    added when the run ends, so the result equals one ``itae`` call over each whole run.
    """

    def __init__(self) -> None:
        self.itae = 0.0
        self.count = 0
        self.sum_sq = 0.0
        self.min_error = math.inf
        self.max_error = -math.inf
        self._carry: tuple[float, float] | None = None  # last sample of the open run
        self._pending = 0.0  # provisional last term of the open run

    def _close_run(self) -> None:
        self.itae += self._pending
        self._pending = 0.0
        self._carry = None

    def add(self, t_s: np.ndarray, error_deg: np.ndarray) -> None:
        """Add a batch (times from the session start, errors; NaN where there is no target)."""
        n = error_deg.size
        if n == 0:
            return
        has = ~np.isnan(error_deg)
        if self._carry is not None and not has[0]:
            self._close_run()
        edges = np.flatnonzero(np.diff(np.concatenate(([0], has.view(np.int8), [0]))))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            seg_t, seg_e = t_s[start:stop], error_deg[start:stop]
            if start == 0 and self._carry is not None:
                seg_t = np.concatenate(([self._carry[0]], seg_t))
                seg_e = np.concatenate(([self._carry[1]], seg_e))
            if seg_t.size >= 2:
                last = float(seg_t[-1] * abs(seg_e[-1]) * (seg_t[-1] - seg_t[-2]))
                self.itae += itae(seg_t, seg_e) - last
                self._pending = last
            self._carry = (float(seg_t[-1]), float(seg_e[-1]))
            if stop < n:
                self._close_run()
        new_err = error_deg[has]
        if new_err.size:
            low, high = error_band(new_err)
            self.count += int(new_err.size)
            self.sum_sq += float(np.dot(new_err, new_err))
            self.min_error = min(self.min_error, low)
            self.max_error = max(self.max_error, high)

    def result(self) -> dict[str, Any]:
        if self.count == 0:
            return {
                "itae": None,
                "samples_with_target": 0,
                "error_band_deg": None,
                "rms_error_deg": None,
            }
        return {
            "itae": self.itae + self._pending,
            "samples_with_target": self.count,
            "error_band_deg": [self.min_error, self.max_error],
            "rms_error_deg": math.sqrt(self.sum_sq / self.count),
        }


class SummaryAccumulator:
    """Feed it the session's samples in order, batch by batch; ``result()`` is the summary."""

    def __init__(self) -> None:
        self._axes = {axis: _AxisAccumulator() for axis in AXES}
        self._axes_true = {axis: _AxisAccumulator() for axis in AXES}
        self._t0: float | None = None
        self._t_last: float | None = None
        self.samples = 0
        self._modes: dict[str, None] = {}
        self._faults: dict[str, float] = {}

    def add(self, rows: Sequence[Sample]) -> None:
        if not rows:
            return
        t = np.fromiter((r[_T] for r in rows), dtype=float, count=len(rows))
        if self._t0 is None:
            self._t0 = float(t[0])
        self._t_last = float(t[-1])
        self.samples += len(rows)
        rel = t - self._t0
        for accs, columns in ((self._axes, _ERR), (self._axes_true, _ERR_TRUE)):
            for axis, col in columns.items():
                e = np.fromiter(
                    (math.nan if r[col] is None else r[col] for r in rows),
                    dtype=float, count=len(rows),
                )
                accs[axis].add(rel, e)
        for r in rows:
            mode = r[_MODE]
            if mode not in self._modes:
                self._modes[str(mode)] = None
            if r[_FAULTS]:
                for fault in str(r[_FAULTS]).split("; "):
                    self._faults.setdefault(fault, float(r[_T]))  # type: ignore[arg-type]

    def add_all(self, batches: Iterable[Sequence[Sample]]) -> SummaryAccumulator:
        for batch in batches:
            self.add(batch)
        return self

    def result(self) -> dict[str, Any]:
        duration = (0.0 if self._t0 is None or self._t_last is None
                    else float(self._t_last - self._t0))  # fmt: skip
        axes = {axis: acc.result() for axis, acc in self._axes.items()}
        scores: dict[str, Any] = {"measured": axes}
        if any(acc.count for acc in self._axes_true.values()):
            scores["true"] = {axis: acc.result() for axis, acc in self._axes_true.items()}
        return {
            "duration_s": duration,
            "samples": self.samples,
            "scores": scores,
            "axes": axes,
            "modes": list(self._modes),
            "faults": [{"fault": f, "first_t_s": t} for f, t in self._faults.items()],
        }
