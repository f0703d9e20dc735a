# controller parameters for the slave side. The law, its gains and the model come from the
# scenario's controller section (the same loader as the offline runner, eaob_teleop.config), the
# delay bounds of its stability checks from the channel section. Start:
#   controller --ros-args --params-file config/nodes/controller_slave.yaml -r __ns:=/slave
# In lockstep add -p use_sim_time:=true. max_packet_age_s can be set at run time.
/slave/controller:
  ros__parameters:
    role: slave
    scenario: phantom_3dof_delayed      # name in config/scenarios/ or a path to a scenario file
    # scenario_overrides: ["key=value", ...]   # as eaob-scenario --set (none by default)
    max_packet_age_s: 0.0               # s; 0 = the scenario's controller.max_age_s (none if unset)
    # |T_c| per joint is saturated to this before it is sent (read-only; at most the device's
    # max_torque_limits, which rejects anything beyond it as a bad message)
    output_torque_limit: 1.0
