# Two set-up commands (see README): `make run` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test

.PHONY: run test install install-test web lint bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

# The exact versions of requirements.lock (scripts/lock.py writes it from pyproject.toml).
# `install` (what `make run` uses) installs KiloBot and what it needs to serve only: the
# lock also pins the test tools, so they are filtered out by name (`-c` keeps the pins).
$(STAMP): pyproject.toml requirements.lock | $(BIN)/python
	$(BIN)/pip install -q -c requirements.lock -e .
	touch $(STAMP)

# `install-test` adds the test tools (pytest, playwright, schemathesis...), same pins.
$(TEST_STAMP): $(STAMP)
	$(BIN)/pip install -q -r requirements.lock -e '.[test]'
	touch $(TEST_STAMP)

install: $(STAMP)

install-test: $(TEST_STAMP)

# The web bundle is built when web/ has a package.json.
web:
	@if [ -f web/package.json ]; then cd web && npm ci --no-audit --no-fund && npm run build; fi

# Install everything, then start the main job.
run: install web
	$(BIN)/kilobot serve

# Install what the tests need (Python packages, the browser for the UI tests), then run the suite.
test: install-test web
	@if [ -f web/package.json ] && ! command -v chromium >/dev/null 2>&1; then \
		apt-get update -qq && apt-get install -y -qq chromium fonts-liberation >/dev/null; fi
	$(BIN)/python -m pytest -q

lint: install-test
	$(BIN)/ruff check app interpreter planner tests benchmarks

bench: install-test
	$(BIN)/kilobot bench all

clean:
	rm -rf $(VENV) web/node_modules web/dist
