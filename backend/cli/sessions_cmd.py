"""``pedestal sessions list|show|export``: recorded sessions from a shell.

Reads ``<data_dir>/sessions.sqlite3`` directly (WAL lets it read while the server records), so
it works with the server running or not. The data directory is ``--data-dir``, else the
settings' ``data_dir`` (``PEDESTAL_DATA_DIR``, ``--config FILE``), as ``pedestal serve`` uses.

    pedestal sessions list [--limit 20] [--offset 0] [--json]
    pedestal sessions show ID [--json]
    pedestal sessions export ID --format csv|json --out FILE   (FILE "-" for stdout)

A run an estop or a fault ended is listed as ``estopped`` or ``fault`` with its end reason, as
the dashboard lists it (``session_outcome``), not as ``completed``.
"""

from __future__ import annotations

import argparse
import json
import sys
from contextlib import closing
from pathlib import Path

from backend.cli import CliError
from backend.recording.export import file_name, iter_export, session_dict, session_outcome
from backend.recording.store import DB_FILE_NAME, SessionRecord, SessionStore
from backend.settings import SettingsError, load_settings


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sessions", help="list, show and export recorded sessions")
    p.add_argument("--data-dir", metavar="DIR", help="data directory (default: settings)")
    p.add_argument("--config", metavar="FILE", help="settings TOML to read data_dir from")
    ssub = p.add_subparsers(dest="sessions_command", required=True)

    ls = ssub.add_parser("list", help="sessions, newest first")
    ls.add_argument("--limit", type=int, default=20, metavar="N")
    ls.add_argument("--offset", type=int, default=0, metavar="N")
    ls.add_argument("--json", action="store_true", help="print one JSON object")
    ls.set_defaults(func=_list)

    show = ssub.add_parser("show", help="one session's metadata and summary")
    show.add_argument("id", type=int, metavar="ID")
    show.add_argument("--json", action="store_true", help="print one JSON object")
    show.set_defaults(func=_show)

    exp = ssub.add_parser("export", help="write a session's samples to a file")
    exp.add_argument("id", type=int, metavar="ID")
    exp.add_argument("--format", choices=("csv", "json"), required=True)
    exp.add_argument("--out", required=True, metavar="FILE", help='output file ("-": stdout)')
    exp.set_defaults(func=_export)


def _open(args: argparse.Namespace) -> SessionStore:
    if args.data_dir:
        data_dir = Path(args.data_dir)
    else:
        try:
            data_dir = load_settings({"config": args.config}).data_dir
        except SettingsError as exc:
            raise CliError(str(exc)) from exc
    path = data_dir / DB_FILE_NAME
    if not path.is_file():
        raise CliError(f"--data-dir {data_dir}: no recorded sessions ({path} does not exist)")
    return SessionStore(path)


def _get(store: SessionStore, session_id: int) -> SessionRecord:
    record = store.get_session(session_id)
    if record is None:
        raise CliError(f"argument ID: session {session_id} does not exist")
    return record


def _check_page(args: argparse.Namespace) -> None:
    if not 1 <= args.limit <= 10_000:
        raise CliError(f"argument --limit: {args.limit} must be within [1, 10000]")
    if args.offset < 0:
        raise CliError(f"argument --offset: {args.offset} must be at least 0")


def _fmt(value: float | None, spec: str = ".4g") -> str:
    return "-" if value is None else format(value, spec)


def _list(args: argparse.Namespace) -> int:
    _check_page(args)
    with closing(_open(args)) as store:
        total, records = store.list_sessions(offset=args.offset, limit=args.limit)
    if args.json:
        print(json.dumps({"total": total, "items": [
            {**session_dict(r), "outcome": session_outcome(r)} for r in records]}))
        return 0
    print(
        f"{'id':>5}  {'state':<11} {'kind':<10} {'start (UTC)':<23} {'dur_s':>8} "
        f"{'samples':>8}  name  (end reason)"
    )
    for r in records:
        duration = (r.summary or {}).get("duration_s")
        start = session_dict(r)["start_utc"][:23]
        reason = f"  ({r.end_reason})" if r.end_reason else ""
        print(
            f"{r.id:>5}  {session_outcome(r):<11} {r.kind:<10} {start:<23} "
            f"{_fmt(duration, '.1f'):>8} {r.sample_count:>8}  {r.name}{reason}"
        )
    print(f"({len(records)} of {total} sessions, from offset {args.offset})")
    return 0


def _show(args: argparse.Namespace) -> int:
    with closing(_open(args)) as store:
        record = _get(store, args.id)
    data = {**session_dict(record), "outcome": session_outcome(record)}
    if args.json:
        print(json.dumps(data))
        return 0
    for key in (
        "id",
        "name",
        "kind",
        "state",
        "start_utc",
        "end_utc",
        "end_reason",
        "sample_count",
        "dropped_samples",
        "decimation",
        "loop_rate_hz",
        "software_version",
    ):
        print(f"{key:<17} {data[key]}")
        if key == "state":
            print(f"{'outcome':<17} {session_outcome(record)}")
    summary = record.summary or {}
    if summary:
        print(f"{'duration_s':<17} {_fmt(summary.get('duration_s'), '.3f')}")
        for axis, s in summary.get("axes", {}).items():
            band = s.get("error_band_deg") or [None, None]
            print(
                f"{axis + ' itae':<17} {_fmt(s.get('itae'))}   error band "
                f"[{_fmt(band[0])}, {_fmt(band[1])}] deg, rms {_fmt(s.get('rms_error_deg'))} deg"
            )
        faults = ", ".join(f["fault"] for f in summary.get("faults", [])) or "none"
        print(f"{'faults':<17} {faults}")
    print(f"{'controller':<17} {json.dumps(record.controller)}")
    print(f"{'trajectory':<17} {json.dumps(record.trajectory)}")
    return 0


def _export(args: argparse.Namespace) -> int:
    with closing(_open(args)) as store:
        record = _get(store, args.id)
        chunks = iter_export(store, record, args.format)
        if args.out == "-":
            for chunk in chunks:
                sys.stdout.write(chunk)
            sys.stdout.flush()
            return 0
        out = Path(args.out)
        partial = out.with_name(out.name + ".partial")
        try:
            with partial.open("w", encoding="utf-8", newline="") as fh:
                for chunk in chunks:
                    fh.write(chunk)
            partial.replace(out)
        except OSError as exc:
            partial.unlink(missing_ok=True)
            raise CliError(f"argument --out: {out}: {exc.strerror or exc}") from exc
    sys.stderr.write(
        f"wrote {record.sample_count} samples of session {record.id} to {out} "
        f"(suggested name {file_name(record, args.format)})\n"
    )
    return 0
