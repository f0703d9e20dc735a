#!/usr/bin/env bash
# The delay relay between /master and /slave (the scenario's channel; in lockstep on /clock).
#   bash scripts/run_relay.sh [--realtime|--lockstep] [--scenario NAME] [--duration S]
# Across a real network leave it out (or pass --scenario "" for zero added delay).
# ROS_DOMAIN_ID from the environment. Ctrl-C / SIGTERM stops it cleanly.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_launch.sh"
launch_env
USAGE="$(basename "$0") [--realtime|--lockstep] [--scenario NAME] [--duration S]"
MODE=realtime SCENARIO=phantom_3dof_delayed DURATION=0
while (( $# )); do
    case "$1" in
        --realtime) MODE=realtime ;;
        --lockstep) MODE=lockstep ;;
        --scenario) [[ $# -ge 2 ]] || usage_error "--scenario needs a value"; SCENARIO="$2"; shift ;;
        --duration) [[ $# -ge 2 ]] || usage_error "--duration needs a value"; DURATION="$2"; shift ;;
        -h|--help) echo "usage: $USAGE"; exit 0 ;;
        *) usage_error "unknown argument: $1" ;;
    esac
    shift
done
start_relay
supervise "$DURATION" || exit 1
