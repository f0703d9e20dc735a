"""The benchmarks behind ``eaob-bench`` (DESIGN "Performance"): :mod:`.observer` (the observer's
step), :mod:`.scenario` (the offline bilateral runner), :mod:`.graph` (the node graph in each
configuration, measured from outside), :mod:`.budget` (the graph's CPU per period by component).
Each result says which path ran (``kernel``, ``baseline``, ``config``). Measured figures and their
history: docs/findings/benchmarks.md.

Why: performance claims are figures a command reproduces, not numbers in prose.
"""

from .budget import bench_graph_budget
from .graph import (GRAPH_CONFIG_SETS, GRAPH_CONFIGS, LATE_PERIOD_S, RATE_TARGETS, SELF_GATED, bench_graph,
                    bench_graph_config, bench_graph_rates, graph_configs, holds_targets, parse_rates)
from .observer import bench_observer, observer_data
from .scenario import SCENARIO_COMPONENTS, bench_scenario

__all__ = ["GRAPH_CONFIGS", "GRAPH_CONFIG_SETS", "LATE_PERIOD_S", "RATE_TARGETS", "SCENARIO_COMPONENTS",
           "SELF_GATED", "bench_graph", "bench_graph_budget", "bench_graph_config", "bench_graph_rates",
           "bench_observer", "bench_scenario", "graph_configs", "holds_targets", "observer_data",
           "parse_rates"]
