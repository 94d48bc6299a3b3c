#!/usr/bin/env bash
# Set up everything the tests need and run the whole suite. Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# The browser test drives Debian's chromium (Playwright's own browser download is not used).
if [ ! -x /usr/bin/chromium ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "scripts/test.sh: /usr/bin/chromium is missing; installing the system package chromium for the browser" \
    "tests: ${SUDO:+sudo }apt-get update && ${SUDO:+sudo }apt-get install -y chromium" >&2
  $SUDO apt-get update && $SUDO apt-get install -y chromium
fi
set +e
.venv/bin/python -m pytest "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  echo "pytest collected no tests: failing on purpose" >&2
  exit 1
fi
exit "$rc"
