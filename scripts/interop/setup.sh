#!/usr/bin/env bash
# Installs the clients of the interop check (issue 15) into
# target/interop-venv: Digi's digi-xbee library and pyserial, from PyPI, at
# the versions below. Run by .ci/run before the tests; tests/interop.rs uses
# this environment and, when .ci/run sets RIG_REQUIRE_INTEROP=1, fails if it
# is missing. Fails loudly when a package cannot be installed.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/interop-venv
# Pinned: the check is of the twin against these clients, and a new release
# of either should be taken on purpose, not by surprise.
packages=(digi-xbee==1.5.0 pyserial==3.5)
if "$venv/bin/python" -c "import digi.xbee, serial" 2>/dev/null; then
  echo "interop: clients already installed in $venv"
  exit 0
fi
python3 -m venv "$venv" || {
  echo "interop: FAILED to create a Python virtual environment in $venv (python3 -m venv)" >&2
  exit 1
}
"$venv/bin/pip" install -q --disable-pip-version-check "${packages[@]}" || {
  echo "interop: FAILED to install ${packages[*]} from PyPI into $venv" >&2
  exit 1
}
"$venv/bin/python" -c "import digi.xbee, serial" || {
  echo "interop: installed, but digi.xbee or serial does not import" >&2
  exit 1
}
echo "interop: installed ${packages[*]} into $venv"
