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

# The exact versions and files of requirements.lock (scripts/lock.py writes it from
# pyproject.toml), hash-checked: pip refuses a file whose sha256 is not the locked one.
# Hash-checking mode admits no editable install, so the locked packages go first
# (`--no-deps`: the lock is the whole closure), then KiloBot itself, editable, `--no-deps`.
# `install` (what `make run` uses) installs only what KiloBot needs to serve: the lock's
# runtime section, which `scripts/lock.py --runtime` prints.
$(STAMP): pyproject.toml requirements.lock | $(BIN)/python
	$(BIN)/python scripts/lock.py --runtime > $(VENV)/requirements-runtime.lock
	$(BIN)/pip install -q --require-hashes --no-deps -r $(VENV)/requirements-runtime.lock
	$(BIN)/pip install -q --no-deps -e .
	$(BIN)/pip check
	touch $(STAMP)

# `install-test` adds the test tools (pytest, playwright, schemathesis...): the whole lock.
$(TEST_STAMP): $(STAMP)
	$(BIN)/pip install -q --require-hashes --no-deps -r requirements.lock
	$(BIN)/pip install -q --no-deps -e '.[test]'
	$(BIN)/pip check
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
