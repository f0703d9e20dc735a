# delay_relay parameters: the network between the sites in simulation, the scenario's channel
# section (Link.from_spec, seeded as the offline runner). Start:
#   delay_relay --ros-args --params-file config/nodes/delay_relay.yaml
# In lockstep add -p use_sim_time:=true (deliveries on each /clock tick). Across a real network,
# leave the relay out, or run it with -p scenario:="" (constant delays below, 0 = none added).
/delay_relay:
  ros__parameters:
    scenario: phantom_3dof_delayed      # "" = constant delays delay_forward_s / delay_backward_s
    # scenario_overrides: ["key=value", ...]   # as eaob-scenario --set (none by default)
    seed: -1                            # -1: the scenario's seed
    delay_forward_s: 0.0                # master -> slave (s), without a scenario
    delay_backward_s: 0.0               # slave -> master (s), without a scenario
    delivery_rate_hz: 1000.0            # realtime delivery timer
    stats_rate_hz: 10.0                 # /relay/stats
