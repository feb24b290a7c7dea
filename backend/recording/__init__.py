"""Recorded sessions: a SQLite store, the writer thread that feeds it off the control loop,
summaries (ITAE, error bands), streamed CSV/JSON export, crash recovery and retention.

Modules: :mod:`columns` (what a sample holds), :mod:`store` (the file), :mod:`writer` (the
queue and the thread), :mod:`summary`, :mod:`export`, :mod:`recovery`, :mod:`retention`, and
:mod:`recorder` (the service component that decides when a session opens and closes).
"""
