#!/usr/bin/env bash
# The recorder: every topic of the graph -> BAG_DIR/<session>/ (rosbag2 layout, MCAP).
#   bash scripts/run_recorder.sh [--lockstep] [--bag-dir DIR] [--session NAME] [--duration S]
# ROS_DOMAIN_ID from the environment. Ctrl-C / SIGTERM stops it and closes the bag.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_launch.sh"
launch_env
USAGE="$(basename "$0") [--realtime|--lockstep] [--bag-dir DIR] [--session NAME] [--duration S]"
MODE=realtime BAG_DIR="$ROOT/bags" SESSION="" DURATION=0
while (( $# )); do
    case "$1" in
        --realtime) MODE=realtime ;;
        --lockstep) MODE=lockstep ;;
        --bag-dir) [[ $# -ge 2 ]] || usage_error "--bag-dir needs a value"; BAG_DIR="$2"; shift ;;
        --session) [[ $# -ge 2 ]] || usage_error "--session needs a value"; SESSION="$2"; shift ;;
        --duration) [[ $# -ge 2 ]] || usage_error "--duration needs a value"; DURATION="$2"; shift ;;
        -h|--help) echo "usage: $USAGE"; exit 0 ;;
        *) usage_error "unknown argument: $1" ;;
    esac
    shift
done
start_recorder "$BAG_DIR" "$SESSION"
supervise "$DURATION" || exit 1
