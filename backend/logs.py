"""Structured logs of the console: one line per event, plain text or JSON (``--log-json``).

Modules log with the standard library and name the event in ``extra``::

    log.info("goto from rest", extra=event("command", command="goto", source="rest"))

:func:`event` puts the event name and its fields under one key so that the JSON formatter can
print them as top-level members and the text formatter can append them as ``key=value``. The
events the console logs: ``start``, ``stop``, ``mode`` (mode changes), ``fault``, ``link_lost``,
``link_recovered``, ``command`` (with its ``source``: rest, ws, rotctld, viser).
"""

from __future__ import annotations

import atexit
import json
import logging
import logging.handlers
import math
import queue
import sys
import time
from typing import Any

_FIELDS = "pedestal_event"
EVENT_FIELDS = _FIELDS
"""The log record attribute that holds an event's fields (:func:`event`)."""


def event(event_name: str, /, **fields: Any) -> dict[str, Any]:
    """The ``extra`` mapping of one event: its name and fields."""
    return {_FIELDS: {"event": event_name, **fields}}


def _plain(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [_plain(v) for v in value]
    return str(value)


class JsonFormatter(logging.Formatter):
    """One JSON object per line: ts (ISO 8601 UTC), level, logger, message, event fields."""

    def format(self, record: logging.LogRecord) -> str:
        stamp = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created))
        out: dict[str, Any] = {
            "ts": f"{stamp}.{int(record.msecs):03d}Z",
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
        }
        fields = getattr(record, _FIELDS, None)
        if isinstance(fields, dict):
            out.update({k: _plain(v) for k, v in fields.items() if k not in out})
        if record.exc_info:
            out["exception"] = self.formatException(record.exc_info)
        return json.dumps(out, separators=(",", ":"))


class TextFormatter(logging.Formatter):
    """``time level logger: message key=value ...``."""

    def __init__(self) -> None:
        super().__init__("%(asctime)s %(levelname)s %(name)s: %(message)s")

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        fields = getattr(record, _FIELDS, None)
        if isinstance(fields, dict):
            text += "".join(f" {k}={_plain(v)}" for k, v in fields.items())
        return text


def configure_logging(level: str = "info", *, json_lines: bool = False) -> None:
    """Send the console's logs to stderr, one line per event.

    Records go through a queue to a listener thread, so a ``log.info`` in the control loop's
    tick (a mode change, a fault) costs a queue put and never waits on stderr.
    """
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(JsonFormatter() if json_lines else TextFormatter())
    global _listener
    if _listener is not None:
        _listener.stop()
    records: queue.SimpleQueue[logging.LogRecord] = queue.SimpleQueue()
    _listener = logging.handlers.QueueListener(records, handler)
    _listener.start()
    atexit.register(_listener.stop)
    root = logging.getLogger()
    for old in list(root.handlers):
        root.removeHandler(old)
    root.addHandler(logging.handlers.QueueHandler(records))
    root.setLevel(level.upper())
    for name in ("uvicorn", "uvicorn.error", "uvicorn.access"):
        lg = logging.getLogger(name)
        lg.handlers.clear()
        lg.propagate = True


_listener: logging.handlers.QueueListener | None = None
