#!/usr/bin/env bash
# The README's main command: set up if needed, then one full simulated bilateral session,
# recorded, and its metrics.
#   bash scripts/demo.sh [SCENARIO] [OUT_DIR]
# SCENARIO (default thesis_5_4_3, the 2-DOF Phantom pair of thesis 5.4.3) bilateral:
#   1. the node graph in lockstep (scripts/run_all.sh SCENARIO --lockstep --composed all: every
#      node in one process, the fastest lockstep configuration here, equal to the runner bit for
#      bit like the others; DEMO_COMPOSED=separate|sites runs it as separate processes or one
#      process per site instead), recorded to
#      bags/demo_<SCENARIO>_<UTC time>/ (rosbag2 layout, MCAP); stopped once phantom_sim has
#      simulated the scenario's duration (the lockstep graph reproduces the offline runner
#      bit-identically on thesis_5_4_3);
#   2. the offline runner `eaob-scenario run SCENARIO --out OUT_DIR` (default runs/demo):
#      metrics.json, timeseries.npz, plots;
#   3. the summary: tracking, force RMSE per side, stable, and where the bag and plots are.
# A single-arm SCENARIO (e.g. thesis_5_3, the former demo) runs only steps 2 and 3.
# ROS_DOMAIN_ID from the environment (default 0).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
source scripts/_launch.sh
T0=$(date +%s)
bash scripts/setup.sh
SCENARIO="${1:-thesis_5_4_3}"
OUT="${2:-runs/demo}"
export MPLBACKEND=Agg
KIND=$(.venv/bin/python -c "import sys; from eaob_teleop.scenario import load_scenario; \
print(load_scenario(sys.argv[1]).data.get('type', 'single_arm'))" "$SCENARIO")
BAG=""
rc=0
if [[ "$KIND" == bilateral ]]; then
    SESSION="demo_${SCENARIO}_$(date -u +%Y%m%d_%H%M%S)"
    BAG="bags/$SESSION"
    LOG="$(mktemp -t eaob_demo_graph.XXXXXX.log)"
    echo "[demo] $SCENARIO: the node graph in lockstep, recorded to $BAG/ (log: $LOG)"
    # the graph stops by itself after DEMO_MAX_S of wall time at most; normally once the
    # simulator logs that the scenario's steps are done
    COMPOSED="${DEMO_COMPOSED:-all}"
    case "$COMPOSED" in
        separate) COMPOSE=() ;;
        sites|all) COMPOSE=(--composed "$COMPOSED") ;;
        *) echo "[demo] DEMO_COMPOSED=$COMPOSED: expected separate, sites or all" >&2; exit 2 ;;
    esac
    echo "[demo] graph: ${COMPOSED} (DEMO_COMPOSED=separate|sites|all)"
    bash scripts/run_all.sh "$SCENARIO" --lockstep "${COMPOSE[@]}" --duration "${DEMO_MAX_S:-900}" \
        --session "$SESSION" > "$LOG" 2>&1 &
    GRAPH=$!
    trap 'kill -TERM "$GRAPH" 2> /dev/null || true; wait "$GRAPH" 2> /dev/null || true; exit 130' INT TERM
    # drain 3 s after the last step (without it the sample recording lost 18 of 2840 inbound
    # packets at the end), then stop the graph
    stop_when_steps_done "$GRAPH" "$LOG" "${DEMO_SETTLE_S:-3}"
    g=0
    wait "$GRAPH" || g=$?
    trap - INT TERM
    grep -E "\[run_all\]|steps done|WARN|ERROR|Traceback" "$LOG" | grep -v "started " || true
    if (( g != 0 )) || ! grep -q "steps done" "$LOG"; then
        echo "[demo] FAILED: the lockstep graph did not finish cleanly (status $g); see $LOG" >&2
        rc=1
    fi
fi
.venv/bin/eaob-scenario run "$SCENARIO" --out "$OUT" || rc=$?
.venv/bin/python - "$OUT/metrics.json" "$BAG" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
out = sys.argv[1].rsplit("/", 1)[0]
print(f"[demo] {m.get('scenario')} ({m.get('type', 'single_arm')}): {m.get('duration_s')} s at "
      f"dt={m.get('dt')}, stable={m.get('stable')}")
fmt = lambda v: ", ".join(f"{x:.4g}" for x in v) if isinstance(v, list) else f"{v:.4g}" if isinstance(v, float) else str(v)
for k, v in (m.get("tracking") or {}).items():
    if isinstance(v, (list, float, int)):
        print(f"[demo]   tracking {k:28s} {fmt(v)}")
for name, e in sorted(m.get("estimators", {}).items()):
    print(f"[demo]   {name:16s} ({e.get('side')}) force RMSE [N m]: {fmt(e.get('force_rmse', []))}")
print(f"[demo] metrics, time series and plots in {out}/")
if sys.argv[2]:
    try:
        from eaob_teleop.bag.reader import BagReader
        c = BagReader(sys.argv[2]).counts
        print(f"[demo] bag: {sys.argv[2]}/ ({sum(c.values())} messages on {len(c)} topics; "
              f"/master/hw/encoder {c.get('/master/hw/encoder', 0)}, /slave/hw/torque {c.get('/slave/hw/torque', 0)})")
    except Exception as exc:  # the summary must not hide the offline results
        print(f"[demo] bag: {sys.argv[2]}/ (not readable: {exc})")
PY
echo "[demo] wall time $(( $(date +%s) - T0 )) s"
exit "$rc"
