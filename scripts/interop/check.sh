#!/usr/bin/env bash
# Interop with the tools labs already have (issue 15), run by .ci/run:
# Digi's digi-xbee library against `rig emulate robot --pty` in API modes 1
# and 2, and a plain pyserial client reading the DSP6001's fixed-length OD
# from `rig emulate dyno --pty`. Installs digi-xbee and pyserial from PyPI
# into target/interop-venv; fails loudly if it cannot.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/interop-venv
if ! "$venv/bin/python" -c "import digi.xbee, serial" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check digi-xbee pyserial || {
    echo "interop: FAILED to install digi-xbee and pyserial from PyPI" >&2
    exit 1
  }
fi
"$venv/bin/python" -c "import digi.xbee, serial; print('interop: digi-xbee', __import__('importlib.metadata').metadata.version('digi-xbee'), 'pyserial', serial.__version__)"
cargo build -q
rig=target/debug/rig
work=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; rm -rf "$work"; }
trap cleanup EXIT
serve() { # name, rig emulate arguments...: prints the PTY path
  local name=$1; shift
  "$rig" emulate "$@" --pty >"$work/$name" 2>/dev/null &
  pids+=($!)
  for _ in $(seq 100); do [ -s "$work/$name" ] && break; sleep 0.05; done
  head -1 "$work/$name"
}
for mode in 1 2; do
  pty=$(serve "robot$mode" robot --api-mode "$mode" --pace)
  echo "interop: digi-xbee on $pty, API mode $mode"
  timeout 120 "$venv/bin/python" scripts/interop/digi_robot.py "$pty" "$mode"
done
pty=$(serve dyno dyno)
echo "interop: pyserial OD on $pty"
timeout 60 "$venv/bin/python" scripts/interop/dyno_od.py "$pty"
echo "interop: all passed"
