#!/usr/bin/env bash
# The interop check (issue 15) on its own, with its log on the terminal:
# installs the clients (setup.sh), then runs tests/interop.rs, which drives
# `rig emulate robot --pty` with Digi's digi-xbee in API modes 1 and 2 and
# `rig emulate dyno --pty` with a plain pyserial client. .ci/run does the same
# as part of the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/../.."
scripts/interop/setup.sh
RIG_REQUIRE_INTEROP=1 cargo test -q --test interop -- --nocapture --test-threads 1
