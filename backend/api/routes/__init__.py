"""One router per resource; each is included in :mod:`backend.api.main`."""
