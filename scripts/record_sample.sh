#!/usr/bin/env bash
# Record the committed sample bag bags/sample/ reproducibly:
#   bash scripts/record_sample.sh [OUT_DIR]          (default OUT_DIR: bags/sample)
# The node graph in lockstep (scripts/run_all.sh sample_session --lockstep --session sample) on
# config/scenarios/sample_session.yaml (thesis_5_4_3 shortened to 3 s, the block moved so that the
# slave is in contact 2.06-2.80 s: free motion and contact), recorded to a temporary --bag-dir and
# stopped once phantom_sim has simulated all round(3 / 0.001) + 1 = 3001 steps (as scripts/demo.sh
# does). Then scripts/_sample_bag.py checks it (every per-step topic: 3001 messages stamped
# t_0..t_3000 once each; outbound seq 0..3000; inbound = the offline runner's delivered packets;
# size < 5 MB) and writes its README.md; only a bag that passes replaces OUT_DIR.
# ~1-2 min (lockstep ~50 steps/s on 2 vCPUs). ROS_DOMAIN_ID from the environment (default: one of
# this script's own, so that another graph on the machine does not mix in).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
source scripts/_launch.sh
OUT="${1:-bags/sample}"
[[ -x .venv/bin/python ]] || { echo "record_sample: .venv missing; run: bash scripts/setup.sh" >&2; exit 1; }
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( 150 + $$ % 60 ))}"
TMP="$(mktemp -d -t eaob_sample.XXXXXX)"
LOG="$TMP/graph.log"
GRAPH=""
cleanup() {
    [[ -n "$GRAPH" ]] && { kill -TERM "$GRAPH" 2> /dev/null || true; wait "$GRAPH" 2> /dev/null || true; }
    rm -rf "$TMP"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
echo "[record_sample] sample_session in lockstep, ROS_DOMAIN_ID=$ROS_DOMAIN_ID (log: $LOG)"
T0=$(date +%s)
bash scripts/run_all.sh sample_session --lockstep --duration "${SAMPLE_MAX_S:-600}" \
    --session sample --bag-dir "$TMP" > "$LOG" 2>&1 &
GRAPH=$!
# the last steps' packets are still in the relay / in flight to the recorder: drain 3 s
stop_when_steps_done "$GRAPH" "$LOG" "${SAMPLE_SETTLE_S:-3}"
g=0
wait "$GRAPH" || g=$?
GRAPH=""
grep -E "steps done|\[run_all\] (stopping|all processes|FAILED)" "$LOG" || true
if (( g != 0 )) || ! grep -q "steps done" "$LOG"; then
    echo "[record_sample] FAILED: the lockstep graph did not finish cleanly (status $g):" >&2
    tail -30 "$LOG" >&2
    exit 1
fi
echo "[record_sample] recorded in $(( $(date +%s) - T0 )) s; checking"
if ! .venv/bin/python scripts/_sample_bag.py "$TMP/sample" --write-readme; then
    KEEP="$(mktemp -d -t eaob_sample_failed.XXXXXX)"
    mv "$TMP/sample" "$LOG" "$KEEP/"
    echo "[record_sample] FAILED: $OUT left as it was; the bag and the log are in $KEEP" >&2
    exit 1
fi
rm -rf "$OUT"
mkdir -p "$(dirname "$OUT")"
mv "$TMP/sample" "$OUT"
echo "[record_sample] $OUT/: $(ls "$OUT" | tr '\n' ' ')($(du -sb "$OUT" | cut -f1) bytes)"
