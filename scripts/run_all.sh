#!/usr/bin/env bash
# Everything of one simulated bilateral session, as separate processes:
#   phantom_sim (both devices), delay_relay, /master and /slave device + observer + controller,
#   recorder (unless --no-record).
#   bash scripts/run_all.sh [SCENARIO] [--lockstep|--realtime] [--composed [sites|all|split]]
#                           [--duration S] [--bag-dir DIR] [--session NAME] [--no-record]
#                           [--key-file FILE]   (auth_key_file of every site node: README "Two hosts")
# --composed [sites]: each site's device + observer + controller in one process (`site`, one
# EventsExecutor), each node with the same parameters as its separate process; the rest unchanged.
# --composed all: every node (recorder, delay_relay, both sites, phantom_sim) in ONE `site`
# process on one EventsExecutor (no inter-process hop).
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
# The processes and their supervision: eaob_teleop/launch/ (python -m eaob_teleop.launch).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_launch.sh"
launch run_all "$@"
