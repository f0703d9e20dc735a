#!/usr/bin/env bash
# The master site: device + observer + controller in /master (separate processes;
# --composed: one process).
#   bash scripts/run_master.sh [--sim] [--realtime|--lockstep] [--composed] [--scenario NAME] [--duration S]
# See scripts/_site.sh for the options. ROS_DOMAIN_ID from the environment.
set -euo pipefail
SIDE=master
source "$(dirname "${BASH_SOURCE[0]}")/_site.sh"
