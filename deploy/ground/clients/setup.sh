#!/usr/bin/env bash
# A venv with the iceoryx2 Python binding at the version the Rust side is built with,
# for deploy/ground/clients/*.py (docs/iceoryx2-clients.md) and the test
# tests/tests/system/python_client.rs.
#
#   deploy/ground/clients/setup.sh [VENV_DIR]
#
# VENV_DIR defaults to $CARGO_TARGET_DIR/pyclient-venv (or the repository's
# target/pyclient-venv when CARGO_TARGET_DIR is unset), where the test looks for it.
# Idempotent: a venv that already imports the pinned version is left alone. Each step is
# time-limited. On success prints `pyclient venv: DIR` and exits 0; on failure one line
# `pyclient setup: <reason>` on stderr and exit 1.
set -euo pipefail

# The iceoryx2 release the workspace's Cargo.lock holds: the shared-memory layouts and
# the service and type checks must be of one version on both sides.
IOX2_VERSION="0.10.0"
PIP_TIMEOUT_S="${FLUXPIN_PYCLIENT_PIP_TIMEOUT_S:-600}"

here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../../.." && pwd)"
target="${CARGO_TARGET_DIR:-$repo/target}"
case "$target" in /*) ;; *) target="$repo/$target" ;; esac
venv="${1:-$target/pyclient-venv}"

die() { echo "pyclient setup: $*" >&2; exit 1; }

have_pinned() {
  [[ -x "$venv/bin/python" ]] &&
    "$venv/bin/python" - "$IOX2_VERSION" <<'EOF' 2>/dev/null
import sys
from importlib.metadata import version
import iceoryx2  # noqa: F401  (the native module loads)
sys.exit(0 if version("iceoryx2") == sys.argv[1] else 1)
EOF
}

if have_pinned; then
  echo "pyclient venv: $venv (iceoryx2 $IOX2_VERSION, already installed)"
  exit 0
fi

command -v python3 >/dev/null 2>&1 ||
  die "python3 not found (apt-get install -y python3 python3-venv)"
mkdir -p "$(dirname "$venv")"
if [[ ! -x "$venv/bin/python" ]]; then
  err="$(timeout 120 python3 -m venv "$venv" 2>&1)" ||
    die "python3 -m venv $venv failed ($(tail -1 <<<"$err")); apt-get install -y python3-venv"
fi
"$venv/bin/python" -m pip --version >/dev/null 2>&1 ||
  die "pip not found in $venv (apt-get install -y python3-venv python3-pip)"
log="$venv/pip.log"
timeout "$PIP_TIMEOUT_S" "$venv/bin/python" -m pip install -q --disable-pip-version-check \
  "iceoryx2==$IOX2_VERSION" >"$log" 2>&1 ||
  die "pip install iceoryx2==$IOX2_VERSION failed or took over ${PIP_TIMEOUT_S} s: $(grep -E 'ERROR|error' "$log" | tail -1) (log $log)"
have_pinned || die "iceoryx2 $IOX2_VERSION installed in $venv but does not import (log $log)"
echo "pyclient venv: $venv (iceoryx2 $IOX2_VERSION)"
