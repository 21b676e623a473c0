#!/usr/bin/env bash
# Build the project's own virtual environment (.venv) if needed, install flexarm with its test
# extras, and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test]'
# bytecode for the editable install, as pip writes it for an ordinary one (every process then
# skips compiling flexarm's sources, also where PYTHONDONTWRITEBYTECODE is set)
.venv/bin/python -m compileall -q src/flexarm > /dev/null
exec .venv/bin/python -m pytest "$@"
