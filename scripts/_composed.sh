# Sourced by scripts/run_all.sh after _launch.sh (not run on its own): the whole graph composed
# into `site` processes (eaob_teleop.nodes.site), every node with the same arguments as its
# separate process (_launch.sh _site_args / _sim_args, the relay's and recorder's own).
#
#   start_composed all BAG_DIR SESSION     one process `all`: recorder (unless RECORD=0),
#                                          delay_relay, /master and /slave device + observer +
#                                          controller, phantom_sim for both devices, on one
#                                          EventsExecutor
#   start_composed split BAG_DIR SESSION   two processes, each pinned to one CPU (site --cpus):
#                                          `sim+sites` (phantom_sim, both sites) on CPU 0,
#                                          `recorder+relay` (recorder unless RECORD=0, delay_relay)
#                                          on CPU 1; unpinned on a 1-CPU machine
#
# phantom_sim is not started last here (it shares a process), so it waits for the graph itself
# before its first sample (realtime_wait_graph, and in lockstep as always): every hw/encoder
# subscribed, every side's estimate and torque_cmd published and, when recording, the recorder
# subscribed to the encoders and truths; nothing is lost at the start.

_composed_nodes() {  # _composed_nodes PART: NODES (site --node arguments) and NAMES of all|sim|io
    local part="$1" side
    NODES=() NAMES=()
    if [[ "$part" != sim ]]; then
        if (( ${RECORD:-0} )); then
            NODES+=(--node recorder --ros-args -p "bag_dir:=$BAG_DIR" -p "session:=$SESSION" $(_sim_time))
            NAMES+=(/recorder)
        fi
        # shellcheck disable=SC2046
        NODES+=(--node delay_relay --ros-args --params-file "$CONFIG/delay_relay.yaml" -p "scenario:=$SCENARIO" $(_sim_time))
        NAMES+=(/delay_relay)
    fi
    [[ "$part" == io ]] && return
    for side in master slave; do
        _site_args "$side"
        NODES+=(--node device --ros-args "${DEVICE_ARGS[@]}" --node observer --ros-args "${OBSERVER_ARGS[@]}"
                --node controller --ros-args "${CONTROLLER_ARGS[@]}")
        NAMES+=("/$side/device" "/$side/observer" "/$side/controller")
    done
    NODES+=(--node phantom_sim --ros-args --params-file "$CONFIG/phantom_sim.yaml" -p "scenario:=$SCENARIO"
            -p "mode:=${MODE:-realtime}" -p realtime_wait_graph:=true -p lockstep_wait_graph:=true -p lockstep_wait_relay:=true
            -p "lockstep_wait_recorder:=$( (( ${RECORD:-0} )) && echo true || echo false)")
    NAMES+=(/phantom_sim)
}

start_composed() {   # start_composed all|split BAG_DIR SESSION
    local how="$1" pin=()
    BAG_DIR="$2" SESSION="$3"
    if [[ "$how" == all ]]; then
        _composed_nodes all
        NODE_NAME="${NAMES[0]}" start all site "${NODES[@]}"
        GRAPH_NODES+=("${NAMES[@]:1}")
        return
    fi
    (( $(nproc) >= 2 )) && pin=(--cpus 1)
    _composed_nodes io
    NODE_NAME="${NAMES[0]}" start recorder+relay site "${pin[@]}" "${NODES[@]}"
    GRAPH_NODES+=("${NAMES[@]:1}")
    (( ${#pin[@]} )) && pin=(--cpus 0)
    _composed_nodes sim
    NODE_NAME="${NAMES[0]}" start sim+sites site "${pin[@]}" "${NODES[@]}"
    GRAPH_NODES+=("${NAMES[@]:1}")
}
