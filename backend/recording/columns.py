"""What one recorded sample holds: the column names, their units and their SQLite types.

A sample is a plain tuple in :data:`SAMPLE_COLUMNS` order, so the control loop's tick listener
builds it with no allocation beyond the tuple and the writer hands it straight to
``executemany``. Names carry their unit (``_deg``, ``_deg_s``, ``_v``, ``_a``, ``_s``), as at
every API boundary; the CSV header is these names and :data:`UNITS` spells the units out.
``*_ref_*`` is the desired value (the trajectory's or the goto's target, paper Eq. 22/25) and
``*_error_deg`` is desired minus actual; they are empty (NULL) while there is no target.

``t_s`` counts from the session's first recorded tick (as the summary's ITAE, Eq. 23, counts
it); ``loop_t_s`` is the control loop's own clock (the state's and the WebSocket frames'
``t_s``) for matching a row with what was shown live. ``phase`` says what the pedestal was
doing: ``approach`` (a trajectory driving to its first pose), ``running`` (on the trajectory's
clock), else the mode (``hold``, ``estop``, ``goto``, ...). Both came after the first release:
rows recorded before them have ``loop_t_s`` and ``phase`` empty and the loop clock in ``t_s``.
``*_true_*``: the pose behind the tooth gap and the error to it, known only where the board is
simulated (empty from a real board and in rows recorded before these columns); the measured
columns are the encoder-derived pose, the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Column:
    name: str
    sql_type: str  # "REAL" | "INTEGER" | "TEXT"
    unit: str  # "" for counts and text
    description: str


SAMPLE_COLUMNS: tuple[Column, ...] = (
    Column("t_s", "REAL", "s", "time from the session's first recorded tick"),
    Column("tick", "INTEGER", "", "control-loop tick number (a gap: decimation or overruns)"),
    Column("pitch_ref_deg", "REAL", "deg", "desired pitch"),
    Column("azimuth_ref_deg", "REAL", "deg", "desired azimuth"),
    Column("pitch_deg", "REAL", "deg", "measured pitch (Eq. 10 on the encoders' rail angles)"),
    Column("azimuth_deg", "REAL", "deg", "measured azimuth (Eq. 10 on the encoders)"),
    Column("pitch_error_deg", "REAL", "deg", "desired minus measured pitch"),
    Column("azimuth_error_deg", "REAL", "deg", "desired minus measured azimuth"),
    Column("theta1_deg", "REAL", "deg", "slider D rail angle"),
    Column("theta2_deg", "REAL", "deg", "slider A rail angle"),
    Column("speed1_deg_s", "REAL", "deg/s", "slider D measured speed"),
    Column("speed2_deg_s", "REAL", "deg/s", "slider A measured speed"),
    Column("speed1_ref_deg_s", "REAL", "deg/s", "slider D speed reference"),
    Column("speed2_ref_deg_s", "REAL", "deg/s", "slider A speed reference"),
    Column("voltage1_v", "REAL", "V", "motor 1 armature voltage"),
    Column("voltage2_v", "REAL", "V", "motor 2 armature voltage"),
    Column("current1_a", "REAL", "A", "motor 1 current"),
    Column("current2_a", "REAL", "A", "motor 2 current"),
    Column("mode", "TEXT", "", "idle|jog|goto|trajectory|hold|estop|fault"),
    Column("faults", "TEXT", "", "active faults, separated by '; '"),
    Column("loop_t_s", "REAL", "s", "control-loop clock (the state's t_s)"),
    Column("phase", "TEXT", "", "approach|running (a trajectory), else the mode"),
    Column("pitch_true_deg", "REAL", "deg",
           "true pitch, behind the tooth gap (simulated board only; empty from a real one)"),
    Column("azimuth_true_deg", "REAL", "deg",
           "true azimuth, behind the tooth gap (simulated board only)"),
    Column("pitch_error_true_deg", "REAL", "deg", "desired minus true pitch (simulated board)"),
    Column("azimuth_error_true_deg", "REAL", "deg",
           "desired minus true azimuth (simulated board)"),
)

COLUMN_NAMES: tuple[str, ...] = tuple(c.name for c in SAMPLE_COLUMNS)
UNITS: dict[str, str] = {c.name: c.unit for c in SAMPLE_COLUMNS}
INDEX: dict[str, int] = {name: i for i, name in enumerate(COLUMN_NAMES)}

Sample = tuple[float | str | None, ...]
"""One row in :data:`COLUMN_NAMES` order."""
