#!/usr/bin/env bash
# The master site: device + observer + controller in /master (separate processes;
# --composed: one process).
#   bash scripts/run_master.sh [--sim] [--realtime|--lockstep] [--composed] [--scenario NAME] [--duration S] [--key-file FILE]
#   --composed  one process (`site`, one EventsExecutor) runs the site's nodes, each with the same
#               parameters as its separate process (with --sim, this side's phantom_sim too);
#               default: one process per node
#   --sim       also start this side's phantom_sim (realtime only: in lockstep one phantom_sim
#               simulates both sides and owns /clock; run_all.sh starts it)
#   --lockstep  the nodes run with use_sim_time (phantom_sim / run_all.sh provides /clock)
# ROS_DOMAIN_ID from the environment. Ctrl-C / SIGTERM stops every process of the site.
# The processes and their supervision: eaob_teleop/launch/ (python -m eaob_teleop.launch).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_launch.sh"
launch run_master "$@"
