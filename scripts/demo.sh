#!/usr/bin/env bash
# The README's main command: set up if needed, then run one full simulated session offline and
# print its metrics. Today that is the single-arm 3-DOF Phantom of thesis 5.3 (IEAOB-1 standard
# and UD forms, 60 s); the bilateral, recorded session comes with the teleoperation core and the
# node suite. Output in runs/demo/ (metrics.json, timeseries.npz, *.png).
#   bash scripts/demo.sh [SCENARIO] [OUT_DIR]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
SCENARIO="${1:-thesis_5_3}"
OUT="${2:-runs/demo}"
export MPLBACKEND=Agg
rc=0
.venv/bin/eaob-scenario run "$SCENARIO" --out "$OUT" || rc=$?
.venv/bin/python - "$OUT/metrics.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
print(f"[demo] {m.get('scenario')}: {m.get('duration_s')} s at dt={m.get('dt')}, stable={m.get('stable')}")
for name, e in sorted(m.get("estimators", {}).items()):
    rmse = ", ".join(f"{v:.4g}" for v in e.get("force_rmse", []))
    print(f"[demo]   {name:16s} ({e.get('side')}) force RMSE [N m]: {rmse}")
print(f"[demo] metrics, time series and plots in {sys.argv[1].rsplit('/', 1)[0]}/")
PY
exit "$rc"
