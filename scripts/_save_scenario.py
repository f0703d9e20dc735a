"""Save the resolved scenario of a recorded session (used by eaob_teleop.launch.cli save_scenario).

    python scripts/_save_scenario.py SCENARIO OUT_FILE [PARAMS_FILE ...]

OUT_FILE gets what :meth:`eaob_teleop.scenario.Scenario.to_yaml` gives (the format of
``eaob-scenario run``'s DIR/scenario.yaml; ``load_scenario(OUT_FILE)`` loads it back): SCENARIO
resolved with no overrides, which is what the observers (started without a parameter file) load.
The ``scenario_overrides`` that a node's parameter file (PARAMS_FILE, ROS ``--params-file`` YAML)
adds for that node only (config/nodes/phantom_sim.yaml: ``runner.divergence_bound=50.0``, the
simulator's stop bound) are named in comment lines at the top of OUT_FILE, one per node.
Written atomically (temporary file + rename). Exit 0, or 1 with a one-line message (scenario or
parameter file does not load).
"""

from __future__ import annotations

import sys
from pathlib import Path

import yaml

from eaob_teleop.scenario import load_scenario
from eaob_teleop.errors import ConfigError


def node_overrides(params_file: Path) -> dict[str, list[str]]:
    """``{node name: scenario_overrides}`` of one ROS parameter file (nodes without the key: [])."""
    doc = yaml.safe_load(params_file.read_text(encoding="utf-8")) or {}
    out = {}
    for node, body in doc.items():
        params = (body or {}).get("ros__parameters", {}) or {}
        out[str(node)] = [s for s in (params.get("scenario_overrides") or []) if s]
    return out


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    scenario, out = argv[0], Path(argv[1])
    per_node: dict[str, list[str]] = {}
    try:
        for f in argv[2:]:
            per_node.update(node_overrides(Path(f)))
    except (OSError, yaml.YAMLError, AttributeError) as exc:
        print(f"cannot read the node parameter files: {exc}", file=sys.stderr)
        return 1
    try:
        cfg = load_scenario(scenario)
    except ConfigError as exc:
        print(f"scenario {scenario}: {exc}", file=sys.stderr)
        return 1
    notes = [f"#   {node}: {', '.join(ov)}" for node, ov in sorted(per_node.items()) if ov]
    text = cfg.to_yaml()
    if notes:
        head, _, body = text.partition("\n")
        text = "\n".join([head, "# scenario_overrides of single nodes (their parameter files), not applied here:", *notes]) + "\n" + body
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
