# phantom_sim parameters: both simulated Phantom Omni devices of one bilateral scenario in one
# process (one /clock owner in lockstep). Start:
#   phantom_sim --ros-args --params-file config/nodes/phantom_sim.yaml
#   phantom_sim --ros-args --params-file config/nodes/phantom_sim.yaml -p mode:=lockstep
# In lockstep run every other node with -p use_sim_time:=true (they act on message stamps).
# role: master | slave runs one device inside -r __ns:=/<side> (realtime; a lockstep pair needs both).
/phantom_sim:
  ros__parameters:
    scenario: phantom_3dof_delayed      # name in config/scenarios/ or a path to a scenario file
    scenario_overrides: ["runner.divergence_bound=50.0"]   # key=value as eaob-scenario --set
    role: both
    mode: realtime                      # realtime (1/dt wall clock) | lockstep (owns /clock)
    seed: -1                            # -1: the scenario's seed
    lockstep_timeout_s: 1.0             # wall time per step before zero torque is applied (counted)
    # once the graph is seen up: time for the pairwise discovery of the chain (device, observer,
    # controller, relay) the simulator cannot see; 0.2 s left the master chain unanswered for the
    # first 2 steps in one demo (2 lockstep timeouts, docs/NOTES.md)
    lockstep_start_delay_s: 1.0
    max_steps: 0                        # 0: the scenario's duration (round(duration_s / dt) + 1)
