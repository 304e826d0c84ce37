#!/usr/bin/env bash
# Creates target/pyenv (a venv) with tests/dev/requirements.txt, pinned, for the tests that check
# flockd's output with independent Python readers. Idempotent; the tests skip (saying so) without it.
# `pyenv.sh zenoh` also installs tests/dev/requirements-zenoh.txt (for the `zenoh` feature's test),
# `pyenv.sh cflib` tests/dev/requirements-cflib.txt (for tests/dev/cflib_cost.sh).
set -euo pipefail
cd "$(dirname "$0")/../.."
ENV=${CARGO_TARGET_DIR:-target}/pyenv
if [ ! -x "$ENV/bin/python" ]; then
  python3 -m venv "$ENV"
fi
"$ENV/bin/pip" install -q --disable-pip-version-check -r tests/dev/requirements.txt
if [ "${1:-}" = zenoh ]; then
  "$ENV/bin/pip" install -q --disable-pip-version-check -r tests/dev/requirements-zenoh.txt
fi
if [ "${1:-}" = cflib ]; then
  "$ENV/bin/pip" install -q --disable-pip-version-check -r tests/dev/requirements-cflib.txt
fi
