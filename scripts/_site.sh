# Sourced by run_master.sh / run_slave.sh: one site (device + observer + controller) in /SIDE.
#   run_SIDE.sh [--sim] [--realtime|--lockstep] [--composed] [--scenario NAME] [--duration S]
#   --composed  one process (`site`, one EventsExecutor) runs the site's nodes, each with the same
#               parameters as its separate process (with --sim, this side's phantom_sim too);
#               default: one process per node
#   --sim       also start this side's phantom_sim (realtime only: in lockstep one phantom_sim
#               simulates both sides and owns /clock; run_all.sh starts it)
#   --lockstep  the nodes run with use_sim_time (phantom_sim / run_all.sh provides /clock)
# ROS_DOMAIN_ID from the environment. Ctrl-C / SIGTERM stops every process of the site.
source "$(dirname "${BASH_SOURCE[0]}")/_launch.sh"
launch_env
USAGE="$(basename "$0") [--sim] [--realtime|--lockstep] [--composed] [--scenario NAME] [--duration S]"
SIM=0 COMPOSED=0 MODE=realtime SCENARIO=phantom_3dof_delayed DURATION=0
while (( $# )); do
    case "$1" in
        --sim) SIM=1 ;;
        --realtime) MODE=realtime ;;
        --lockstep) MODE=lockstep ;;
        --composed) COMPOSED=1 ;;
        --scenario) [[ $# -ge 2 ]] || usage_error "--scenario needs a value"; SCENARIO="$2"; shift ;;
        --duration) [[ $# -ge 2 ]] || usage_error "--duration needs a value"; DURATION="$2"; shift ;;
        -h|--help) echo "usage: $USAGE"; exit 0 ;;
        *) usage_error "unknown argument: $1" ;;
    esac
    shift
done
if (( SIM )) && [[ "$MODE" == lockstep ]]; then
    usage_error "--sim with --lockstep: the lockstep simulator serves both sides; use run_all.sh --lockstep"
fi
_log "site /$SIDE, $MODE$( (( COMPOSED )) && echo ", composed"), scenario $SCENARIO, ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}"
if (( COMPOSED )); then
    start_site "$SIDE" $( (( SIM )) && echo --sim)
else
    (( SIM )) && start_sim "$SIDE"
    start_site "$SIDE"
fi
supervise "$DURATION" || exit 1
