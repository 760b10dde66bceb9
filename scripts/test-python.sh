#!/usr/bin/env bash
# The Python package's tests: builds spinx (python/, PyO3 + maturin) into a virtual environment
# under target/, then runs its pytest suite from the repository root (where ../shared/gtm-t2 is
# found). $SPINX_BIN, the CLI built by `cargo test` or `cargo build`, lets the tests compare
# the package with the CLI bit for bit.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${SPINX_VENV:-$PWD/target/venv-python}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q --disable-pip-version-check "maturin>=1.7,<2" pytest numpy pandas scipy
# A debug build sharing target/ with cargo's own: the library is compiled once for both.
(cd python && VIRTUAL_ENV="$venv" CARGO_TARGET_DIR="$PWD/../target" "$venv/bin/maturin" develop -q)
if [ -z "${SPINX_BIN:-}" ] && [ -x target/debug/spinx ]; then
  export SPINX_BIN="$PWD/target/debug/spinx"
fi
rc=0
"$venv/bin/python" -m pytest -q python/tests || rc=$?
# pytest's exit 5: it collected no test. Here that means the suite went missing: a failure.
if [ "$rc" -eq 5 ]; then
  echo "error: pytest collected no tests from python/tests" >&2
  exit 1
fi
exit "$rc"
