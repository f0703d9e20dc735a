#!/usr/bin/env bash
# The delay relay between /master and /slave (the scenario's channel; in lockstep on /clock).
#   bash scripts/run_relay.sh [--realtime|--lockstep] [--scenario NAME] [--duration S]
# Across a real network leave it out (or pass --scenario "" for zero added delay).
# ROS_DOMAIN_ID from the environment. Ctrl-C / SIGTERM stops it cleanly.
# The processes and their supervision: eaob_teleop/launch/ (python -m eaob_teleop.launch).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_launch.sh"
launch run_relay "$@"
