"""Scenarios: the files every run starts from (offline runner, node graph, replay, benchmarks).

``load_scenario(NAME | PATH, overrides)`` finds, parses, overrides and validates a file and
returns a :class:`Scenario`; :mod:`.load` reads YAML and ``--set``, :mod:`.validate` holds the
schemas, :mod:`.schema` the loaded scenario. A scenario is a
YAML mapping (config/scenarios/NAME.yaml); everything a run needs is in it::

    description: "3.7 simulation 1, clean: IEAOB-1 vs Nicosia, RTOB, NDO"   # one line, for `list`
    type: single_arm            # the runner this file is for (default single_arm)
    model: planar_2dof          # eaob_teleop.models.make_model name
    model_params: {}            # keyword arguments of make_model (optional)
    dt: 0.001                   # control / sample period (s)
    duration_s: 20.0
    seed: 0                     # encoder noise seed (every loop gets the same realization)
    plant:                      # the simulated truth
      theta: [1.0, 2.0]         # default: the model's nominal theta
      vv: [0.065, 0.065]        # default 0
      vc: [0.013, 0.013]        # default 0
      q0: [0.0, 0.0]            # default 0
      qd0: [0.0, 0.0]           # default 0
      substeps: 2               # RK4 steps per control period
    sensor: {resolution: null, noise_var: 0.0}      # encoder: quantization (rad), noise variance (rad^2)
    desired:                    # one entry per joint: q_d = offset + sum amp sin(freq t + phase)
      - {offset: 0.0, sines: [{amp: 0.5, freq: 1.0}]}
      - {sines: [{amp: 0.7, freq: 1.0, phase_pi: 0.0}]}
    controller: {law: computed_torque, Kp: [49, 49], Kd: [14, 14], tau_max: null}
    environment:                # summed; [] or omitted = free motion
      - {type: spring_wall, stiffness: [5, 10], position: [0.3, 0.3], damping: 0, direction: 1}
    estimators:                 # NAME (the metrics key) -> kind + constructor keywords
      ieaob1: {kind: ieaob, order: 1, x0: [...], P0: [...], Q: [...], R: [1.0e-7, 1.0e-7]}
      nicosia: {kind: nicosia, K1: [20, 20], K2: [500, 500], theta: [1.0, 2.0]}
      rtob_passive: {kind: rtob, cutoff: 500, loop: ieaob1}   # optional: ride along another loop
    runner: {divergence_bound: 50.0, merge_gap_s: 0.0}

Every estimator runs in its own closed loop (the controller is fed by that estimator) unless it
says ``loop: OTHER``: then it observes OTHER's loop (same measurements and torques) passively.
An estimator entry set to ``null`` (``--set estimators.rtob=null``) is dropped.

Overrides: ``key=value`` with a dotted key (list entries by index: ``plant.q0.1=0.2``); the value is
parsed as YAML (``[1e-4,1e-4]``, ``null``, ``true``). Numbers like ``1e-4`` are floats here (plain
YAML 1.1 would read them as strings).

Validation (:func:`validate`) happens before a run and raises :class:`~eaob_teleop.errors.ConfigError`
naming the dotted key and the value: unknown key at any level, unknown model / estimator kind /
environment type / controller law, wrong vector length (against the model's n, n_theta or the
estimator's state size), non-finite numbers, negative covariances or gains. Finally each estimator
is constructed once with its parameters, so anything its own constructor rejects is reported at
load time too.
"""

from __future__ import annotations

from .load import apply_overrides, find_scenario, list_scenarios, load_yaml, parse_value, scenario_dirs, set_dotted
from .schema import Scenario, load_scenario
from .validate import SCENARIO_TYPES, SIDES, build_model, estimator_state_size, validate, validate_estimator

__all__ = [
    "Scenario",
    "load_scenario",
    "load_yaml",
    "parse_value",
    "apply_overrides",
    "set_dotted",
    "validate",
    "validate_estimator",
    "estimator_state_size",
    "build_model",
    "scenario_dirs",
    "list_scenarios",
    "find_scenario",
    "SCENARIO_TYPES",
    "SIDES",
]
