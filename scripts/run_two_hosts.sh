#!/usr/bin/env bash
# Master and slave sites on two hosts of this machine: network namespaces joined by veth links
# (master - relay - slave; the relay host in between runs the delay emulator), DDS across them.
#   sudo bash scripts/run_two_hosts.sh [--realtime|--lockstep] [--composed] [--scenario NAME] [--duration S]
#                                      [--bag-dir DIR] [--session NAME] [--no-record] [--key-file FILE]
# Needs root (ip netns). Each host records what it sees: BAG_DIR/master|relay|slave/SESSION/.
# In lockstep the one phantom_sim that steps both devices (and owns /clock) runs on the relay
# host; in realtime each host simulates its own device. The namespaces are removed at the end,
# however it ends (a killed run's are removed by the next). Ctrl-C / SIGTERM / --duration stop
# every process cleanly (exit 0). On two real machines: README "Two hosts".
# The processes and their supervision: eaob_teleop/launch/hosts.py (python -m eaob_teleop.launch).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_launch.sh"
launch run_two_hosts "$@"
