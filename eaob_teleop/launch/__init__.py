"""The graph's processes per configuration and their supervision: :mod:`.graph` says which node
executables run with which arguments (per site, per composition, per mode), :mod:`.supervise`
starts, watches and stops them, :mod:`.cli` is scripts/run_*.sh (``python -m eaob_teleop.launch``).

Why: one definition of the graph for the scripts, the benchmarks and the tests. No rclpy here
(the graph-up wait, :mod:`.graph_up`, runs as a child process).
"""

from .graph import (COMPOSITIONS, CONFIG_DIR, LaunchError, Proc, device_fit, graph_processes,
                    recorder_processes, relay_processes, site_processes)
from .supervise import Supervisor, child_env, exit_policy

__all__ = ["COMPOSITIONS", "CONFIG_DIR", "LaunchError", "Proc", "Supervisor", "child_env", "device_fit",
           "exit_policy", "graph_processes", "recorder_processes", "relay_processes", "site_processes"]
