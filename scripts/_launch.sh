# Sourced by scripts/run_*.sh (not run on its own): the environment, and starting / supervising /
# stopping node processes (the part of `ros2 launch` these scripts need; launch is not installable
# here).
#
#   launch_env                  ROOT, the venv's bin on PATH, localhost discovery by default;
#                               ROS_DOMAIN_ID is taken from the environment as it is (default 0)
#   start NAME CMD [ARGS...]    start CMD in the background (its output prefixed with [NAME])
#   supervise [DURATION_S]      wait until Ctrl-C / SIGTERM / SIGHUP (a closed terminal),
#                               DURATION_S seconds (0 = forever), a critical child's exit, or no
#                               child left; then stop every child: SIGINT (rclpy shuts down
#                               cleanly), in reverse start order; after STOP_TIMEOUT_S (default
#                               5 s) SIGKILL. A second signal during the stop does not cut it
#                               short. Every child dies with this script however it ends (SIGKILL
#                               included): launch_env exports EAOB_DIE_WITH_PARENT, and each node
#                               arms a parent-death SIGTERM (nodes/_common.die_with_parent).
#                               When a child exits on its own, _exit_policy (by its start NAME)
#                               decides whether the session stops:
#                                 stop      device, controller, a `site` process holding either,
#                                           phantom_sim, and any name not in the table: everything
#                                           stops at once (a device without its controller only
#                                           has its watchdog; the simulator is the hardware)
#                                 continue  recorder, delay_relay, observer: one log line says why
#                                           going on is safe, the rest runs to the session's end
#                               Until the graph is up (the wait before a duration starts) any exit
#                               stops: that is a failed start, not a session without one node.
#                               Exit status 0 on Ctrl-C / SIGTERM / the end of the duration when
#                               every child stopped cleanly; 1 with a message naming the process
#                               if a critical child exited on its own or a child did not stop
#                               cleanly; 1 ("DEGRADED", naming them) at the session's end if a
#                               non-critical child exited during it.
# A child that exits with status 0 on its own is "done" (not a failure) when SITE_DONE_OK=1.
#   stop_when_steps_done PID LOG SETTLE_S
#                               (for a caller that started run_all.sh --lockstep in the
#                               background, PID, output in LOG) wait until phantom_sim logs that
#                               every step is done, let the graph drain SETTLE_S seconds (the
#                               relay's last deliveries reach the recorder), then TERM the graph
#                               (a background job of a non-interactive shell ignores SIGINT).

launch_env() {
    ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
    if [[ ! -x "$ROOT/.venv/bin/python" ]]; then
        echo "$(basename "$0"): $ROOT/.venv missing; run: bash scripts/setup.sh" >&2
        exit 1
    fi
    export PATH="$ROOT/.venv/bin:$PATH"
    export VIRTUAL_ENV="$ROOT/.venv"
    # the ROS wheels re-exec each interpreter once to set LD_LIBRARY_PATH unless this is set; a
    # value inherited from another venv must not stop ours from doing so
    unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
    export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
    export PYTHONUNBUFFERED=1
    # every node started here dies with this script, however it ends (SIGKILL, a second Ctrl-C
    # mid-stop): the nodes arm a parent-death signal (eaob_teleop.nodes._common.die_with_parent)
    export EAOB_DIE_WITH_PARENT=$$
    CONFIG="$ROOT/config/nodes"
    CHILD_PIDS=()
    CHILD_NAMES=()
    GRAPH_NODES=()       # fully qualified node names the duration waits for
}

_log() { echo "[$(basename "$0" .sh)] $*" >&2; }

start() {
    local name="$1"; shift
    if ! command -v "$1" > /dev/null; then
        _log "FAILED: executable '$1' (for $name) not found; run: bash scripts/setup.sh"
        stop_all
        exit 1
    fi
    # own process group (set -m), so a terminal's Ctrl-C reaches only this script, which then
    # stops the children in order; stdout/stderr prefixed with the process name
    set -m
    # env --default-signal=INT: a launcher started where SIGINT is ignored (nohup, a background
    # job of a script) would hand that on, and its children would not stop on the SIGINT below
    ( exec env --default-signal=INT "$@" > >(sed -u "s|^|[$name] |") 2> >(sed -u "s|^|[$name] |" >&2) ) &
    set +m
    CHILD_PIDS+=("$!")
    CHILD_NAMES+=("$name")
    GRAPH_NODES+=("${NODE_NAME:-/$name}")
    _log "started $name (pid $!): $*"
}

stop_all() {
    # in reverse start order, one at a time: the simulator (the data source) first, the recorder
    # last, so each node stops while little traffic is left in flight
    local i pid deadline code rc=0
    for (( i = ${#CHILD_PIDS[@]} - 1; i >= 0; i-- )); do
        pid="${CHILD_PIDS[$i]}"
        kill -INT "$pid" 2> /dev/null || true
        deadline=$(( $(date +%s) + ${STOP_TIMEOUT_S:-5} ))
        while kill -0 "$pid" 2> /dev/null && (( $(date +%s) < deadline )); do sleep 0.05; done
        if kill -0 "$pid" 2> /dev/null; then
            _log "${CHILD_NAMES[$i]} (pid $pid) did not stop within ${STOP_TIMEOUT_S:-5} s: SIGKILL"
            kill -KILL -- "-$pid" 2> /dev/null || kill -KILL "$pid" 2> /dev/null || true
            rc=1
        fi
        code=0
        wait "$pid" 2> /dev/null || code=$?
        if (( code != 0 )) && (( rc == 0 )); then
            _log "${CHILD_NAMES[$i]} (pid $pid) exited with status $code when stopped"
            rc=1
        fi
        # the process group: the output filters (sed) and anything the node left behind
        kill -TERM -- "-$pid" 2> /dev/null || true
    done
    CHILD_PIDS=()
    return "$rc"
}

_exit_policy() {     # _exit_policy NAME: what the exit of child NAME (start NAME ...) means
    # "stop" (critical: the session stops) or "continue: WHY" (the session goes on; WHY is logged)
    case "$1" in
        master/device|slave/device|master/controller|slave/controller) echo stop ;;
        master/site|slave/site|all|sim+sites) echo stop ;;      # hold a device and a controller
        phantom_sim|master/phantom_sim|slave/phantom_sim) echo stop ;;   # the simulated hardware
        recorder) echo "continue: nothing more is recorded" ;;
        delay_relay) echo "continue: the link is down; the controllers go to their safe torque" \
            "on their link timeout (max_packet_age_s, the scenario's controller.max_age_s, or" \
            "link_timeout_s: twice the channel's upper delay bound, at least 0.25 s)" ;;
        master/observer|slave/observer) echo "continue: no estimates, so the controller sends no" \
            "commands and the device's watchdog applies zero torque plus damping" ;;
        recorder+relay) echo "continue: nothing more is recorded and the link is down; the" \
            "controllers go to their safe torque on their link timeout" ;;
        *) echo stop ;;      # unknown: critical
    esac
}

supervise() {
    local duration="${1:-0}" reason="" t_end=0 i pid code policy degraded=() gone=()
    trap 'reason="signal"' INT TERM HUP
    local up_pid="" d_ns
    d_ns=$(awk -v d="$duration" 'BEGIN { printf "%.0f", d * 1e9 }')
    if [[ "$d_ns" != 0 ]]; then    # the duration starts once every node is in the graph
        python "$ROOT/scripts/_graph_up.py" --timeout "${STARTUP_TIMEOUT_S:-60}" "${GRAPH_NODES[@]}" &
        up_pid=$!
    fi
    while [[ -z "$reason" ]]; do
        if [[ -n "$up_pid" ]] && ! kill -0 "$up_pid" 2> /dev/null; then
            if wait "$up_pid"; then
                _log "all ${#GRAPH_NODES[@]} nodes up; running ${duration} s"
                t_end=$(( $(date +%s%N) + d_ns ))
            else
                reason="FAILED: the graph did not come up"
            fi
            up_pid=""
        fi
        for i in "${!CHILD_PIDS[@]}"; do
            pid="${CHILD_PIDS[$i]}"
            if ! kill -0 "$pid" 2> /dev/null; then
                code=0
                wait "$pid" || code=$?
                gone+=("$pid")
                policy="$(_exit_policy "${CHILD_NAMES[$i]}")"
                if [[ "$code" == 0 && "${SITE_DONE_OK:-0}" == 1 ]]; then
                    reason="done: ${CHILD_NAMES[$i]} finished"
                elif [[ "$policy" == continue:* && -z "$up_pid" ]]; then
                    _log "${CHILD_NAMES[$i]} (pid $pid) exited with status $code; the session continues: ${policy#continue: }"
                    degraded+=("${CHILD_NAMES[$i]} (pid $pid, status $code)")
                else
                    reason="FAILED: ${CHILD_NAMES[$i]} (pid $pid) exited with status $code"
                    if [[ "$policy" == continue:* ]]; then reason+=" before every node was up"; fi
                fi
                unset 'CHILD_PIDS[i]' 'CHILD_NAMES[i]'
                CHILD_PIDS=("${CHILD_PIDS[@]}"); CHILD_NAMES=("${CHILD_NAMES[@]}")
                break
            fi
        done
        if [[ -z "$reason" && "$t_end" != 0 && $(date +%s%N) -ge "$t_end" ]]; then
            reason="duration ${duration} s over"
        fi
        if [[ -z "$reason" && ${#CHILD_PIDS[@]} == 0 ]]; then
            reason="no process left"
        fi
        [[ -z "$reason" ]] && sleep 0.1
    done
    # a second Ctrl-C (or TERM, HUP) while stopping must not leave half the graph running: the
    # stop goes on (and a launcher killed outright takes its nodes along: EAOB_DIE_WITH_PARENT)
    trap '_log "signal while stopping: the stop goes on"' INT TERM HUP
    [[ -n "$up_pid" ]] && { kill -INT "$up_pid" 2> /dev/null; wait "$up_pid" 2> /dev/null || true; }
    _log "stopping (${reason}): ${CHILD_NAMES[*]:-nothing left}"
    local rc=0
    stop_all || rc=1
    # what is left of the process groups of the children that exited on their own (their output
    # filters have read the last lines by now)
    for pid in "${gone[@]}"; do kill -TERM -- "-$pid" 2> /dev/null || true; done
    trap - INT TERM HUP
    if (( ${#degraded[@]} )); then
        local list
        list="$(printf '%s, ' "${degraded[@]}")"
        _log "DEGRADED: the session went on without ${list%, }; see the output above; exit status 1"
    fi
    if [[ "$reason" == FAILED* ]]; then
        _log "$reason; see its output above"
        return 1
    fi
    if (( rc != 0 )); then
        _log "FAILED: a process did not stop cleanly"
        return 1
    fi
    if (( ${#degraded[@]} )); then
        _log "the remaining processes stopped cleanly"
        return 1
    fi
    _log "all processes stopped cleanly"
    return 0
}

# --- the graph's processes (MODE=realtime|lockstep, SCENARIO set by the caller) -----------------

# -p use_sim_time:=true for every node but phantom_sim in lockstep
_sim_time() { [[ "${MODE:-realtime}" == lockstep ]] && echo "-p use_sim_time:=true" || true; }

# -p overrides that fit the device parameter file to the scenario's joint count (none when the
# file already has that many joints): joint_names joint1..jointN, and the file's first
# torque_limits / damping entries for every joint
_device_fit() {      # _device_fit SIDE
    python - "$SCENARIO" "$CONFIG/device_$1.yaml" 2> /dev/null <<'PY'
import sys, yaml
from eaob_teleop.scenario import load_scenario
n = load_scenario(sys.argv[1]).build_model().n
p = next(iter(yaml.safe_load(open(sys.argv[2])).values()))["ros__parameters"]
if len(p["joint_names"]) != n:
    f = lambda v: "[" + ",".join([repr(float(v))] * n) + "]"
    print("-p joint_names:=[" + ",".join(f"joint{i + 1}" for i in range(n)) + "]",
          f"-p torque_limits:={f(p['torque_limits'][0])} -p damping:={f(p['damping'][0])}")
PY
}

_site_args() {       # _site_args SIDE: DEVICE_ARGS, OBSERVER_ARGS, CONTROLLER_ARGS (what follows --ros-args)
    # the observer's model and estimator are the scenario's estimators.SIDE entry (the offline
    # runner's builder); config/nodes/observer_SIDE.yaml is the scenario-free configuration
    local side="$1" st fit
    st="$(_sim_time)"
    fit="$(_device_fit "$side")" || { _log "FAILED: scenario $SCENARIO does not load"; stop_all; exit 1; }
    # shellcheck disable=SC2206
    DEVICE_ARGS=(--params-file "$CONFIG/device_$side.yaml" -r __ns:=/$side $fit $st)
    # shellcheck disable=SC2206
    OBSERVER_ARGS=(-r __ns:=/$side -p "role:=$side" -p "scenario:=$SCENARIO" $st)
    # shellcheck disable=SC2206
    CONTROLLER_ARGS=(--params-file "$CONFIG/controller_$side.yaml" -r __ns:=/$side -p "scenario:=$SCENARIO" $st)
}

start_site() {       # start_site SIDE [--sim]: device + observer + controller of one site
    # COMPOSED=1: one `site` process (one EventsExecutor) runs them, each node with the same
    # arguments as its separate process, plus this side's realtime phantom_sim with --sim;
    # otherwise one process per node (--sim: start_sim SIDE is the caller's)
    local side="$1"
    _site_args "$side"
    if (( ${COMPOSED:-0} )); then
        local nodes=(--node device --ros-args "${DEVICE_ARGS[@]}" --node observer --ros-args "${OBSERVER_ARGS[@]}"
                     --node controller --ros-args "${CONTROLLER_ARGS[@]}")
        local names=("/$side/device" "/$side/observer" "/$side/controller")
        if [[ "${2:-}" == --sim ]]; then
            _sim_args "$side"
            nodes+=(--node phantom_sim --ros-args "${SIM_ARGS[@]}")
            names+=("/$side/phantom_sim")
        fi
        NODE_NAME="${names[0]}" start "$side/site" site "${nodes[@]}"
        GRAPH_NODES+=("${names[@]:1}")
        return
    fi
    start "$side/device" device --ros-args "${DEVICE_ARGS[@]}"
    start "$side/observer" observer --ros-args "${OBSERVER_ARGS[@]}"
    start "$side/controller" controller --ros-args "${CONTROLLER_ARGS[@]}"
}

start_sim() {        # start_sim ROLE: phantom_sim of one side (realtime) or both (ROLE=both)
    local role="$1"
    if [[ "$role" == both ]]; then
        # lockstep: step 0 only once every node of the graph (and the recorder, if any) is up
        start phantom_sim phantom_sim --ros-args --params-file "$CONFIG/phantom_sim.yaml" \
            -p "scenario:=$SCENARIO" -p "mode:=${MODE:-realtime}" \
            -p realtime_wait_graph:=true -p lockstep_wait_graph:=true -p lockstep_wait_relay:=true -p "lockstep_wait_recorder:=$( (( ${RECORD:-0} )) && echo true || echo false)"
    else
        _sim_args "$role"
        start "$role/phantom_sim" phantom_sim --ros-args "${SIM_ARGS[@]}"
    fi
}

_sim_args() {        # _sim_args SIDE: SIM_ARGS of this side's phantom_sim (what follows --ros-args)
    SIM_ARGS=(--params-file "$CONFIG/phantom_sim.yaml" -r __ns:=/"$1" -p "role:=$1" -p "scenario:=$SCENARIO"
              -p "mode:=${MODE:-realtime}")
}

start_relay() {
    # shellcheck disable=SC2046
    start delay_relay delay_relay --ros-args --params-file "$CONFIG/delay_relay.yaml" \
        -p "scenario:=$SCENARIO" $(_sim_time)
}

save_scenario() {    # save_scenario BAG_DIR SESSION: the resolved $SCENARIO -> BAG_DIR/SESSION/scenario.yaml
    # (eaob-scenario's DIR/scenario.yaml format; scripts/_save_scenario.py); refuses a session
    # directory that already holds a bag, as the recorder would. Once per session (SCENARIO_SAVED).
    local dir="$1/$2"
    [[ "${SCENARIO_SAVED:-}" == "$dir" ]] && return 0
    if [[ -e "$dir/metadata.yaml" ]] || compgen -G "$dir/*.mcap" > /dev/null; then
        _log "FAILED: $dir already holds a bag; choose another --session or --bag-dir"
        exit 1
    fi
    mkdir -p "$dir"
    if ! python "$ROOT/scripts/_save_scenario.py" "$SCENARIO" "$dir/scenario.yaml" \
            "$CONFIG/phantom_sim.yaml" "$CONFIG/delay_relay.yaml" "$CONFIG/controller_master.yaml" \
            "$CONFIG/controller_slave.yaml"; then
        _log "FAILED: cannot save scenario $SCENARIO to $dir/scenario.yaml"
        exit 1
    fi
    _log "scenario saved to $dir/scenario.yaml"
    SCENARIO_SAVED="$dir"
}

start_recorder() {   # start_recorder BAG_DIR [SESSION]
    # with SCENARIO set (run_all.sh) the session directory first gets scenario.yaml
    # (save_scenario), so the session name is fixed here: SESSION or the recorder's own default
    local session="${2:-}"
    if [[ -n "${SCENARIO:-}" ]]; then
        session="${session:-session_$(date -u +%Y%m%d_%H%M%S)}"
        save_scenario "$1" "$session"
    fi
    local args=(--ros-args -p "bag_dir:=$1")
    [[ -n "$session" ]] && args+=(-p "session:=$session")
    # shellcheck disable=SC2046
    if command -v recorder > /dev/null; then
        start recorder recorder "${args[@]}" $(_sim_time)
    else    # no console script installed (yet): the module
        start recorder python -m eaob_teleop.nodes.recorder "${args[@]}" $(_sim_time)
    fi
}

usage_error() { _log "$1"; echo "usage: $USAGE" >&2; exit 2; }

stop_when_steps_done() {   # stop_when_steps_done PID LOG SETTLE_S
    local pid="$1" log="$2" settle="$3"
    while kill -0 "$pid" 2> /dev/null; do
        if grep -q "lockstep: .* steps done" "$log"; then
            sleep "$settle"
            kill -TERM "$pid" 2> /dev/null || true
            return 0
        fi
        sleep 0.5
    done
}
