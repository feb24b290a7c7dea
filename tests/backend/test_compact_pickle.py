"""Tick messages pickle as their constructor and field values, and come back equal."""

from __future__ import annotations

import math
import pickle
from dataclasses import dataclass, field, fields

import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.boards.base import LinkStatus
from backend.compact_pickle import pickled_by_fields
from backend.control_loop import PeriodSummary, TickSample
from backend.motion.messages import MotionStatus, Tick
from pedestal_core.modes import Mode

finite = st.floats(allow_nan=False, allow_infinity=False)


def sample(fill: float = math.nan, **values: object) -> TickSample:
    base: dict[str, object] = {f.name: fill for f in fields(TickSample)}
    base.update(tick=7, t_s=0.035, period_s=0.005, mode="jog", faults=("stall",),
                trajectory_id=None)  # fmt: skip
    base.update(values)
    return TickSample(**base)  # type: ignore[arg-type]


def status(link: LinkStatus, summary: PeriodSummary) -> MotionStatus:
    return MotionStatus(ticks=7, overruns=1, mode=Mode.JOG, faults=(), goal=(10.0, -20.0),
                        progress=("t1", "run", 1.5, 4.0), ended=None, controller_mode="fpi",
                        envelope_fault_only=False, outside_envelope_deg=0.0, period=summary,
                        link=link, dropped_ticks=3)  # fmt: skip


@given(pitch=finite, azimuth=finite, p99=finite)
def test_a_tick_comes_back_equal(pitch: float, azimuth: float, p99: float) -> None:
    link = LinkStatus("sim", connected=True, frames=12, details={"stalls": 2})
    tick = Tick(sample(0.25, pitch_deg=pitch, azimuth_deg=azimuth),  # NaN != NaN: no NaN
                status(link, PeriodSummary(7, 0.005, p99, 0.0061, 0.0001)))  # fmt: skip
    back = pickle.loads(pickle.dumps(tick, protocol=5))
    assert back == tick and type(back.status.mode) is Mode
    assert back.status.link is not link and back.status.link.details == {"stalls": 2}


def test_nan_fields_stay_nan() -> None:
    back = pickle.loads(pickle.dumps(sample()))
    assert math.isnan(back.pitch_ref_deg) and back.faults == ("stall",)


def test_the_pickle_names_the_class_not_dataclasses_state_functions() -> None:
    data = pickle.dumps(sample(), protocol=5)
    assert b"TickSample" in data and b"_dataclass_setstate" not in data


def test_a_one_field_class_round_trips() -> None:
    back = pickle.loads(pickle.dumps(_One(3)))
    assert back == _One(3)


def test_a_field_outside_init_is_refused_at_decoration() -> None:
    @dataclass
    class Derived:
        a: int
        b: int = field(init=False, default=0)

    with pytest.raises(TypeError, match=r"Derived: fields \['b'\] are not __init__"):
        pickled_by_fields(Derived)


@pickled_by_fields
@dataclass(frozen=True, slots=True)
class _One:
    value: int
