#!/usr/bin/env bash
# Installs what the browser check (tests/console_browser.rs, issue 19)
# drives: Debian's chromium and chromium-driver (/usr/bin/chromium,
# /usr/bin/chromedriver), from the machine's own package archive. Run by
# .ci/run before the tests; with RIG_REQUIRE_BROWSER=1 (set there) the test
# fails when chromedriver is missing instead of saying it skipped. Fails
# loudly when the packages cannot be installed.
set -euo pipefail
if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then
  echo "browser: $(chromium --version 2>/dev/null | head -1); $(chromedriver --version | head -1)"
  exit 0
fi
sudo=$([ "$(id -u)" = 0 ] || echo sudo)
# A fresh machine may have no package lists yet: fetch them and try again.
$sudo apt-get install -y -q chromium chromium-driver >&2 ||
  { $sudo apt-get update -q >&2 && $sudo apt-get install -y -q chromium chromium-driver >&2; } || {
  echo "browser: FAILED to install chromium and chromium-driver (apt-get)" >&2
  exit 1
}
echo "browser: $(chromium --version 2>/dev/null | head -1); $(chromedriver --version | head -1)"
