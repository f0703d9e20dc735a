#!/usr/bin/env bash
# Demo: set up, run the disturbed single-arm estimator comparison of thesis 3.7 (simulation 1)
# offline, print its metrics. Output in runs/demo/ (metrics.json, run.mcap, *.png).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
SCENARIO="${1:-thesis_3_7_sim1_disturbed}"
OUT="${2:-runs/demo}"
if ! .venv/bin/python -c 'import importlib.util, sys; sys.exit(importlib.util.find_spec("eaob_teleop.cli.scenario") is None)'; then
    echo "[demo] eaob-scenario is not available yet (no eaob_teleop.cli.scenario): nothing to run"
    exit 0
fi
export MPLBACKEND=Agg
.venv/bin/eaob-scenario run "$SCENARIO" --out "$OUT"
.venv/bin/python - "$OUT/metrics.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
print(f"[demo] {m.get('scenario')}: {m.get('duration_s')} s at dt={m.get('dt')}, stable={m.get('stable')}")
for name, e in sorted(m.get("estimators", {}).items()):
    rmse = ", ".join(f"{v:.4g}" for v in e.get("force_rmse", []))
    print(f"[demo]   {name:14s} ({e.get('side')}) force RMSE [N m]: {rmse}")
print(f"[demo] full metrics: {sys.argv[1]}")
PY
