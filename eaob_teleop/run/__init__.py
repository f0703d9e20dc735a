"""Offline runs of scenarios: the single-arm loops (one closed loop per estimator) and the
bilateral loop (two devices, the operator, the environment, the laws, the channel), their
results, metrics (metrics.json), plots and output folder (timeseries.npz, run.mcap).

The runners build every object through :mod:`eaob_teleop.scenario.assemble`, as the node graph
does.
"""

from __future__ import annotations

from .bilateral import BilateralResult, bilateral_metrics, run_bilateral
from .outputs import write_outputs
from .progress import ProgressBar
from .results import EST_FIELDS, TRUTH_FIELDS, LoopResult, Result
from .single_arm import run_scenario, scenario_metrics

__all__ = ["run_scenario", "run_bilateral", "write_outputs", "scenario_metrics", "bilateral_metrics",
           "Result", "BilateralResult", "LoopResult", "ProgressBar", "TRUTH_FIELDS", "EST_FIELDS"]
