#!/usr/bin/env bash
# Make a committed link capture (tests/captures/NAME): run
# tests/campaigns/capture/campaign.toml over a PTY to `rig emulate robot
# --pty EMULATOR-OPTIONS…`, capture the link, and keep the capture beside the
# run directory (reports left out). Rerun it when the driver's bytes change
# on purpose; `tests/link_faults.rs` replays every folder.
#
#   scripts/make-capture.sh NAME API_MODE EMULATOR-OPTIONS...
set -euo pipefail
cd "$(dirname "$0")/.."
name=$1; mode=$2; shift 2
cargo build -q
rig=target/debug/rig
work=$(mktemp -d)
trap 'kill "$emu" 2>/dev/null || true; rm -rf "$work"' EXIT
"$rig" emulate robot --pty --api-mode "$mode" "$@" >"$work/pty" 2>/dev/null &
emu=$!
for _ in $(seq 50); do [ -s "$work/pty" ] && break; sleep 0.1; done
pty=$(head -1 "$work/pty")
cat >"$work/station.toml" <<TOML
name = "pty"

[robot]
kind = "serial"
port = "$pty"
baud = 57600
api_mode = $mode
robot = "$PWD/fixtures/robots/taylroach.toml"
layout = "taylroach-v1"
TOML
"$rig" run tests/campaigns/capture/campaign.toml --station "$work/station.toml" \
  --capture "$work/link.jsonl" --out "$work/runs" -q >/dev/null
dest=tests/captures/$name
rm -rf "$dest"
mkdir -p "$dest"
cp "$work/link.jsonl" "$dest/"
cp -r "$work"/runs/*/ "$dest/run"
rm -rf "$dest/run/report.md" "$dest/run/report.html" "$dest/run/figures" \
  "$dest/run/tables" "$dest/run/data-dictionary.csv"
echo "scripts/make-capture.sh: wrote $dest ($(wc -l <"$dest/link.jsonl") records)" >&2
