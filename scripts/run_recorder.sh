#!/usr/bin/env bash
# The recorder: every topic of the graph -> BAG_DIR/<session>/ (rosbag2 layout, MCAP).
#   bash scripts/run_recorder.sh [--lockstep] [--bag-dir DIR] [--session NAME] [--duration S]
# ROS_DOMAIN_ID from the environment. Ctrl-C / SIGTERM stops it and closes the bag.
# The processes and their supervision: eaob_teleop/launch/ (python -m eaob_teleop.launch).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_launch.sh"
launch run_recorder "$@"
