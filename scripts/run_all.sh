#!/usr/bin/env bash
# Everything of one simulated bilateral session, as separate processes:
#   phantom_sim (both devices), delay_relay, /master and /slave device + observer + controller,
#   recorder (unless --no-record).
#   bash scripts/run_all.sh [SCENARIO] [--lockstep|--realtime] [--composed] [--duration S]
#                           [--bag-dir DIR] [--session NAME] [--no-record]
# --composed: each site's device + observer + controller in one process (`site`, one
# EventsExecutor), each node with the same parameters as its separate process; the rest unchanged.
# SCENARIO: any bilateral scenario (default phantom_3dof_delayed): the simulator, the relay, the
# controllers and the observers (estimators.master / estimators.slave) all load it; the devices
# get its joint count. --lockstep: phantom_sim owns /clock and steps only when both torques
# are in, every other node runs with use_sim_time. --duration S: stop everything after S seconds
# of wall time (default: until Ctrl-C). ROS_DOMAIN_ID from the environment. Ctrl-C, SIGTERM or
# the end of --duration stop every process cleanly (exit 0); a process that dies first stops the
# rest and the script exits 1 naming it.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_launch.sh"
launch_env
USAGE="$(basename "$0") [SCENARIO] [--lockstep|--realtime] [--composed] [--duration S] [--bag-dir DIR] [--session NAME] [--no-record]"
MODE=realtime COMPOSED=0 SCENARIO=phantom_3dof_delayed DURATION=0 RECORD=1 BAG_DIR="$ROOT/bags" SESSION=""
while (( $# )); do
    case "$1" in
        --realtime) MODE=realtime ;;
        --lockstep) MODE=lockstep ;;
        --composed) COMPOSED=1 ;;
        --duration) [[ $# -ge 2 ]] || usage_error "--duration needs a value"; DURATION="$2"; shift ;;
        --bag-dir) [[ $# -ge 2 ]] || usage_error "--bag-dir needs a value"; BAG_DIR="$2"; shift ;;
        --session) [[ $# -ge 2 ]] || usage_error "--session needs a value"; SESSION="$2"; shift ;;
        --no-record) RECORD=0 ;;
        -h|--help) echo "usage: $USAGE"; exit 0 ;;
        -*) usage_error "unknown option: $1" ;;
        *) SCENARIO="$1" ;;
    esac
    shift
done
_log "scenario $SCENARIO, $MODE$( (( COMPOSED )) && echo ", composed sites"), duration ${DURATION} s (0 = until Ctrl-C), ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}"
# the subscribers first, so that nothing the simulator publishes at its start is missed
(( RECORD )) && start_recorder "$BAG_DIR" "$SESSION"
start_relay
start_site master
start_site slave
start_sim both
supervise "$DURATION" || exit 1
