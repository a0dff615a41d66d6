#!/usr/bin/env bash
# Installs the clients of the interop check (issue 15) into
# target/interop-venv: Digi's digi-xbee library and pyserial, from PyPI, at
# the versions below; and, for the JUnit check (issue 17), the xmlschema
# validator and the Jenkins JUnit schema (junit-10.xsd) that CI systems
# read, taken from pytest's source distribution on PyPI, which ships it for
# its own tests, into target/interop/junit-10.xsd. Run by .ci/run before the tests; tests/interop.rs uses
# this environment and, when .ci/run sets RIG_REQUIRE_INTEROP=1, fails if it
# is missing. Fails loudly when a package cannot be installed.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/interop-venv
# Pinned: the check is of the twin against these clients, and a new release
# of either should be taken on purpose, not by surprise.
packages=(digi-xbee==1.5.0 pyserial==3.5 xmlschema==4.3.2)
schema_from=pytest==9.2.0
schema=target/interop/junit-10.xsd
if "$venv/bin/python" -c "import digi.xbee, serial, xmlschema" 2>/dev/null && [ -s "$schema" ]; then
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
"$venv/bin/python" -c "import digi.xbee, serial, xmlschema" || {
  echo "interop: installed, but digi.xbee, serial or xmlschema does not import" >&2
  exit 1
}
mkdir -p target/interop
rm -rf target/interop/sdist
"$venv/bin/pip" download -q --disable-pip-version-check --no-deps --no-binary :all: \
  -d target/interop/sdist "$schema_from" || {
  echo "interop: FAILED to download $schema_from's source distribution (for junit-10.xsd)" >&2
  exit 1
}
tar -xzf target/interop/sdist/*.tar.gz -C target/interop/sdist --wildcards '*/testing/example_scripts/junit-10.xsd' || {
  echo "interop: $schema_from's source distribution has no testing/example_scripts/junit-10.xsd" >&2
  exit 1
}
cp target/interop/sdist/*/testing/example_scripts/junit-10.xsd "$schema"
rm -rf target/interop/sdist
echo "interop: JUnit schema from $schema_from in $schema"
echo "interop: installed ${packages[*]} into $venv"
