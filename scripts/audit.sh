#!/usr/bin/env bash
# Audit KiloBot's locked dependencies for known vulnerabilities.
#
#   scripts/audit.sh                 # requirements.lock (pip-audit) and web/package-lock.json (npm audit)
#   scripts/audit.sh --format json   # any further option goes to pip-audit
#   scripts/audit.sh --dry-run       # read the lock and name what would be audited; ask no service
#
# pip-audit asks an advisory service (PyPI's JSON API, by default) about every locked
# package, and npm audit asks the npm registry's advisory endpoint about the web
# bundle's packages, so both need network access to those services. Exits 1 when an
# advisory is found or a service cannot answer. Not part of CI: an advisory published
# tomorrow must not turn an unchanged commit red. See docs/security.md.
set -uo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-.venv/bin/python}"
if ! "$PYTHON" -c "import pip_audit" 2>/dev/null; then
    echo "pip-audit is not installed: make install" >&2
    exit 2
fi
dry=0
for a in "$@"; do [ "$a" = "--dry-run" ] && dry=1; done
rc=0
# --strict: a package the service cannot answer for is a failure, not a silent skip
"$PYTHON" -m pip_audit -r requirements.lock --no-deps --disable-pip --strict \
    --progress-spinner off --desc on "$@" || rc=1
if [ "$dry" = 1 ]; then
    echo "npm audit: web/package-lock.json ($(grep -c '"node_modules/' web/package-lock.json) packages) not asked (dry run)"
else
    (cd web && npm audit --package-lock-only) || rc=1
fi
exit $rc
