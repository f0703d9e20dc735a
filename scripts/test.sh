#!/usr/bin/env bash
# Set up (scripts/setup.sh, fast when up to date), then run the test suite; extra arguments go to
# pytest (e.g. `bash scripts/test.sh -k msgs -x`, `bash scripts/test.sh test/integration`). The exit
# code is pytest's.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
export MPLBACKEND=Agg  # no display in CI; the plots are PNG files anyway
# DDS discovery stays on this host (tests start nodes; nothing should talk to the LAN).
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# Default to the whole of test/ unless paths to test were given (`bash scripts/test.sh test/models`).
targets=(test/)
for a in "$@"; do
    if [[ "$a" != -* && -e "${a%%::*}" ]]; then targets=(); break; fi
done
set +e
.venv/bin/python -m pytest "${targets[@]}" -q -ra "$@"
rc=$?
set -e
echo "[test] pytest exit code $rc"
exit "$rc"
