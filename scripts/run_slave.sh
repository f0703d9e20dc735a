#!/usr/bin/env bash
# The slave site: device + observer + controller in /slave (separate processes;
# --composed: one process).
#   bash scripts/run_slave.sh [--sim] [--realtime|--lockstep] [--composed] [--scenario NAME] [--duration S]
# See scripts/_site.sh for the options. ROS_DOMAIN_ID from the environment.
set -euo pipefail
SIDE=slave
source "$(dirname "${BASH_SOURCE[0]}")/_site.sh"
