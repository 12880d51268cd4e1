# Two entry points: `make run` (a simulated match) and `make test` (lint, types, imports, unit, tests).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
ROBOT ?= alpha
RUN_ARGS ?=

.PHONY: run team run-robot test lint setup bench clean

$(STAMP): pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check -c requirements.lock -e '.[dev]'
	touch $@

# The team's test certificates (mutual TLS binds each robot's data to it: docs/security.md),
# made here, never committed; again when the team changes (only new names are issued).
PKI := etc/zenoh/pki
PKI_STAMP := $(PKI)/.issued

$(PKI_STAMP): etc/team.toml etc/defaults.toml | $(STAMP)
	$(BIN)/csfd team certs --config-dir etc --out $(PKI)
	touch $@

setup: $(STAMP) $(PKI_STAMP)

# A simulated match: our four daemons in one shared world against the zonal opponents.
run: $(STAMP) $(PKI_STAMP)
	$(BIN)/csfd match --opponents zonal $(RUN_ARGS)

# The team without a match: four daemons, each in a simulated world of its own, over zenoh.
team: $(STAMP) $(PKI_STAMP)
	$(BIN)/csfd team run --sim $(RUN_ARGS)

# One robot's daemon on simulated devices.
run-robot: $(STAMP) $(PKI_STAMP)
	$(BIN)/csfd run --sim --robot $(ROBOT) $(RUN_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy
	$(BIN)/lint-imports
	$(BIN)/python -m csfd.tools.verify_unit etc/systemd/csfd@.service

test: lint $(PKI_STAMP)
	$(BIN)/pytest -n 2 --dist loadfile -q

bench: $(STAMP)
	$(BIN)/csfd bench loop --seconds 60

clean:
	rm -rf $(VENV)
