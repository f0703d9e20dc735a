#!/usr/bin/env bash
# Everything of one simulated bilateral session, as separate processes:
#   phantom_sim (both devices), delay_relay, /master and /slave device + observer + controller,
#   recorder (unless --no-record).
#   bash scripts/run_all.sh [SCENARIO] [--lockstep|--realtime] [--composed [sites|all|split]]
#                           [--duration S] [--bag-dir DIR] [--session NAME] [--no-record]
# --composed [sites]: each site's device + observer + controller in one process (`site`, one
# EventsExecutor), each node with the same parameters as its separate process; the rest unchanged.
# --composed all: every node (recorder, delay_relay, both sites, phantom_sim) in ONE `site`
# process on one EventsExecutor (no inter-process hop; scripts/_composed.sh).
# --composed split: two `site` processes pinned to one CPU each: phantom_sim + both sites on
# CPU 0, recorder + delay_relay on CPU 1.
# SCENARIO: any bilateral scenario (default phantom_3dof_delayed): the simulator, the relay, the
# controllers and the observers (estimators.master / estimators.slave) all load it; the devices
# get its joint count. --lockstep: phantom_sim owns /clock and steps only when both torques
# are in, every other node runs with use_sim_time. --duration S: stop everything after S seconds
# of wall time (default: until Ctrl-C). Recorded sessions hold BAG_DIR/SESSION/scenario.yaml, the
# resolved scenario every node loaded (eaob_teleop.scenario.load_scenario reads it back); SESSION
# defaults to session_<UTC time>. ROS_DOMAIN_ID from the environment. Ctrl-C, SIGTERM or
# the end of --duration stop every process cleanly (exit 0). A device, controller or phantom_sim
# that dies stops the rest and the script exits 1 naming it; a dead recorder, relay or observer
# is reported and the session runs on, then exits 1 (DEGRADED): README "When a node dies".
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_launch.sh"
source "$(dirname "${BASH_SOURCE[0]}")/_composed.sh"
launch_env
USAGE="$(basename "$0") [SCENARIO] [--lockstep|--realtime] [--composed [sites|all|split]] [--duration S] [--bag-dir DIR] [--session NAME] [--no-record]"
MODE=realtime COMPOSED=0 COMPOSED_GRAPH="" SCENARIO=phantom_3dof_delayed DURATION=0 RECORD=1 BAG_DIR="$ROOT/bags" SESSION=""
while (( $# )); do
    case "$1" in
        --realtime) MODE=realtime ;;
        --lockstep) MODE=lockstep ;;
        --composed)          # an optional composition word: sites (the default), all, split
            COMPOSED=1
            case "${2:-}" in sites) shift ;; all|split) COMPOSED_GRAPH="$2"; shift ;; esac ;;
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
_log "scenario $SCENARIO, $MODE$( (( COMPOSED )) && echo ", composed ${COMPOSED_GRAPH:-sites}"), duration ${DURATION} s (0 = until Ctrl-C), ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}"
# the subscribers first, so that nothing the simulator publishes at its start is missed; the
# session directory gets the resolved scenario (scenario.yaml) before the recorder starts
if (( RECORD )); then
    SESSION="${SESSION:-session_$(date -u +%Y%m%d_%H%M%S)}"    # the recorder's own default name
    save_scenario "$BAG_DIR" "$SESSION"
    if [[ -z "$COMPOSED_GRAPH" ]]; then start_recorder "$BAG_DIR" "$SESSION"; fi
fi
if [[ -n "$COMPOSED_GRAPH" ]]; then     # all | split: the whole graph in one or two processes
    start_composed "$COMPOSED_GRAPH" "$BAG_DIR" "$SESSION"
else
    start_relay
    start_site master
    start_site slave
    start_sim both
fi
supervise "$DURATION" || exit 1
