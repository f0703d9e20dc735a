# Sourced by scripts/run_*.sh, demo.sh and record_sample.sh (not run on its own).
#
#   launch SCRIPT [ARGS...]     exec the launcher, python -m eaob_teleop.launch SCRIPT ARGS (the
#                               graph's processes and their supervision: eaob_teleop/launch/), with
#                               this checkout's .venv; SCRIPT is run_all, run_master, run_slave,
#                               run_relay or run_recorder. The launcher keeps the script's pid, so
#                               a signal to the script reaches it.
#   stop_when_steps_done PID LOG SETTLE_S
#                               (for a caller that started run_all.sh --lockstep in the
#                               background, PID, output in LOG) wait until phantom_sim logs that
#                               every step is done (showing its progress lines on stderr), let
#                               the graph drain SETTLE_S seconds (the
#                               relay's last deliveries reach the recorder), then TERM the graph
#                               (a background job of a non-interactive shell ignores SIGINT).

launch() {
    local root
    root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
    if [[ ! -x "$root/.venv/bin/python" ]]; then
        echo "$(basename "$0"): $root/.venv missing; run: bash scripts/setup.sh" >&2
        exit 1
    fi
    # the ROS wheels re-exec each interpreter once to set LD_LIBRARY_PATH unless this is set; a
    # value inherited from another venv must not stop ours from doing so
    unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
    exec "$root/.venv/bin/python" -m eaob_teleop.launch "$@"
}

stop_when_steps_done() {   # stop_when_steps_done PID LOG SETTLE_S
    local pid="$1" log="$2" settle="$3" shown="" line
    while kill -0 "$pid" 2> /dev/null; do
        if grep -q "lockstep: .* steps done" "$log"; then
            sleep "$settle"
            kill -TERM "$pid" 2> /dev/null || true
            return 0
        fi
        # phantom_sim's progress lines ("lockstep: K of N steps (R steps/s, ~S s left)"), each once
        line="$(grep -o "lockstep: [0-9]* of [0-9]* steps.*" "$log" | tail -n 1 || true)"
        if [[ -n "$line" && "$line" != "$shown" ]]; then
            echo "[$(basename "$0" .sh)] graph: ${line#lockstep: }" >&2
            shown="$line"
        fi
        sleep 0.5
    done
}
