#!/usr/bin/env bash
# Check that a report.html opens in headless Chromium without errors and
# that its figures render: dumps the DOM (every inline <svg> must be there),
# takes a full-page screenshot to look at, and fails on any console error.
#
#   scripts/check-report-html.sh reports/paper-emulated/report.html [out.png]
#
# Installs Debian's chromium if it is missing (needs root and the package
# registry); not part of the test suite, which must not need a browser.
set -euo pipefail
page=$(realpath "${1:?usage: $0 REPORT.html [SCREENSHOT.png]}")
shot=$(realpath -m "${2:-${page%.html}.png}")
if ! command -v chromium >/dev/null; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
flags=(--headless --no-sandbox --disable-gpu --disable-quic --no-first-run
       --disable-background-networking --disable-component-update --disable-sync
       --user-data-dir="$profile" --enable-logging=stderr --v=0)
dom=$(chromium "${flags[@]}" --dump-dom "file://$page" 2>"$profile/log")
want=$(grep -c '<svg' "$page" || true)
got=$(grep -c '<svg' <<<"$dom" || true)
if [ "$got" -ne "$want" ] || [ "$want" -eq 0 ]; then
  echo "check-report-html: $page: $got of $want figures in the rendered page" >&2
  exit 1
fi
if grep -E 'Uncaught|CONSOLE\(.*(error|Error)' "$profile/log"; then
  echo "check-report-html: $page: errors in the console (above)" >&2
  exit 1
fi
chromium "${flags[@]}" --window-size=1000,6000 --screenshot="$shot" "file://$page" 2>/dev/null
echo "check-report-html: $page opened without errors; $got figures rendered; screenshot $shot"
