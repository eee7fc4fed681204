#!/usr/bin/env bash
# Installs the Python packages of tools/qp-compare (requirements.txt: numpy, scipy, osqp,
# proxsuite, pinned) into the project-local, git-ignored .venv/ at the repository root. Never
# system-wide. Idempotent: does nothing when .venv already has exactly these requirements.
# Called by `tools/setup.sh --qp-compare`; needs only python3 with venv and pip.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
venv="$root/.venv"
req="$root/tools/qp-compare/requirements.txt"
stamp="$venv/.qp-compare-requirements"
PYTHON="${PYTHON:-python3}"
if [[ ! -x "$venv/bin/python" ]]; then
    echo "qp-compare setup: creating $venv"
    "$PYTHON" -m venv "$venv"
fi
if cmp -s "$req" "$stamp"; then
    echo "qp-compare setup: $venv already has $req"
    exit 0
fi
echo "qp-compare setup: installing $req into $venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
cp "$req" "$stamp"
