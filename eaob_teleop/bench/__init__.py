"""The benchmarks behind ``eaob-bench`` (DESIGN "Performance"): :mod:`.observer` (the observer's
step), :mod:`.scenario` (the offline bilateral runner), :mod:`.graph` (the node graph in each
configuration, measured from outside), :mod:`.budget` (the graph's CPU per period by component).
Each result says which path ran (``kernel``, ``baseline``, ``config``). Measured figures and their
history: docs/findings/benchmarks.md.

Why: performance claims are figures a command reproduces, not numbers in prose.
"""

from .budget import bench_graph_budget
from .graph import (GRAPH_CONFIG_SETS, GRAPH_CONFIGS, LATE_PERIOD_S, SELF_GATED, bench_graph, bench_graph_config,
                    graph_configs)
from .observer import bench_observer, observer_data
from .scenario import SCENARIO_COMPONENTS, bench_scenario

__all__ = ["GRAPH_CONFIGS", "GRAPH_CONFIG_SETS", "LATE_PERIOD_S", "SCENARIO_COMPONENTS", "SELF_GATED",
           "bench_graph", "bench_graph_budget", "bench_graph_config", "bench_observer", "bench_scenario",
           "graph_configs", "observer_data"]
