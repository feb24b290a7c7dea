# Two-command quick start: `make run` and `make test`. Both create .venv and install the
# project (editable) on first use; the stamp file makes a second call skip the install
# unless pyproject.toml changed.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: run test lint bench install clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	@echo "starting the console on the simulated pedestal (Ctrl-C stops it; motors off)"
	$(VENV)/bin/pedestal serve

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

# the numba kernels are compiled (or loaded from their cache) once, beside the type checker,
# before the test processes that use them start: on a fresh checkout each would compile its own.
# The browser tests (marked in tests/conftest.py) run after the rest, two at a time: beside
# the CPU-bound command-line tests a starved page answered a click after 20 s or let its
# jog's dead-man lapse (CI). Both runs always run; the target fails if either does.
test: $(STAMP)
	$(VENV)/bin/ruff check .
	@$(PY) -m pedestal_core.warmup & warm=$$!; $(VENV)/bin/mypy; status=$$?; \
		wait $$warm || status=1; exit $$status
	@status=0; $(PY) -m pytest -m "not browser" || status=1; \
		$(PY) -m pytest -m browser -n 2 || status=1; exit $$status

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[dev,bench]'
	$(PY) -m benchmarks

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
