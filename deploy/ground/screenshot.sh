#!/usr/bin/env bash
# The README's Yamcs screenshot: Yamcs displaying a live run's rho_m.
#
#   deploy/ground/screenshot.sh [OUT.png]     (default docs/yamcs-rho-m.png)
#
# Starts a Yamcs of its own (yamcs-ctl.sh, ports 18090/18015/18025 unless
# FLUXPIN_YAMCS_*_PORT say otherwise, directory $CARGO_TARGET_DIR/yamcs-shot), flies a
# 90 s real-time far-equilibrium run with a set-target to 0.7005 m sent through Yamcs
# 10 s in, waits, takes a headless-Chromium screenshot of the parameter page of rho_m
# (chart tab, its last minute), then stops the run and the Yamcs it started. Needs Java 17, the venv and
# Debian's chromium (apt-get install -y chromium).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="${1:-$root/docs/yamcs-rho-m.png}"
target="${CARGO_TARGET_DIR:-$root/target}"
export FLUXPIN_YAMCS_DIR="${FLUXPIN_YAMCS_DIR:-$target/yamcs-shot}"
export FLUXPIN_YAMCS_HTTP_PORT="${FLUXPIN_YAMCS_HTTP_PORT:-18090}"
export FLUXPIN_YAMCS_TM_PORT="${FLUXPIN_YAMCS_TM_PORT:-18015}"
export FLUXPIN_YAMCS_TC_PORT="${FLUXPIN_YAMCS_TC_PORT:-18025}"
sil="${SIL:-$target/release/sil}"
[[ -x "$sil" ]] || { echo "screenshot: $sil not built (cargo build --release --workspace --bins)" >&2; exit 1; }
work="$(mktemp -d)"
run_pid=
cleanup() {
  if [[ -n "$run_pid" ]]; then kill -INT "$run_pid" 2>/dev/null || true; wait "$run_pid" 2>/dev/null || true; fi
  bash "$here/yamcs-ctl.sh" down >/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
rm -rf "$FLUXPIN_YAMCS_DIR"
bash "$here/yamcs-ctl.sh" up
cat >"$work/live.toml" <<TOML
[control]
target = "far"
rate_hz = 10.0

[initial]
d_rho_m = 0.0003

[run]
mode = "realtime"
duration_s = 90.0

[ground]
tm_udp = "127.0.0.1:$FLUXPIN_YAMCS_TM_PORT"
tc_udp = "127.0.0.1:$FLUXPIN_YAMCS_TC_PORT"
TOML
"$sil" run "$work/live.toml" --out "$work/run" >"$work/sil.log" 2>&1 &
run_pid=$!
sleep 10
py=(bash "$here/yamcs-ctl.sh" python)
"${py[@]}" "$here/yamcs_tool.py" "127.0.0.1:$FLUXPIN_YAMCS_HTTP_PORT" command set_target rho_m=0.7005 rate_m_s=0
sleep 20
"${py[@]}" "$here/screenshot.py" \
  "http://127.0.0.1:$FLUXPIN_YAMCS_HTTP_PORT/telemetry/parameters/fluxpin/rho_m/-/chart?c=fluxpin__realtime" \
  "$out" --wait 12 --size 1400x860 --click "1 m"
