#!/usr/bin/env bash
# Audit the installed dependencies of KiloBot for known vulnerabilities with pip-audit.
#
#   scripts/audit.sh                 # the project's virtual environment (.venv)
#   scripts/audit.sh --format json   # any further pip-audit option
#
# pip-audit asks an advisory service (PyPI's, by default) about every installed
# package, so it needs network access to it. It is not part of CI: an advisory
# published tomorrow must not turn an unchanged commit red. See docs/security.md.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-.venv/bin/python}"
if ! "$PYTHON" -c "import pip_audit" 2>/dev/null; then
    echo "pip-audit is not installed: $PYTHON -m pip install -e '.[test]'" >&2
    exit 2
fi
# kilobot itself is installed editable and is not on PyPI: skip it.
exec "$PYTHON" -m pip_audit --skip-editable --progress-spinner off --desc on "$@"
