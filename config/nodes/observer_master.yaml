# observer parameters for the master side: the 3-DOF Phantom IEAOB-1 of thesis_5_3
# (Table 5.1 theta / friction / Q / R, P0 relative to the parameter magnitudes; see
# config/scenarios/thesis_5_3.yaml). Start:
#   observer --ros-args --params-file config/nodes/observer_master.yaml -r __ns:=/master
# Q and R can be changed at run time (next step); x0 and P0 apply on the ~/reset service.
/master/observer:
  ros__parameters:
    model: phantom_omni_3dof
    role: master
    order: 1
    form: standard
    estimate_theta: true
    estimate_friction: true
    max_gap_s: 0.1
    theta: [0.001438, 0.000691, 0.000389, 0.002213, 0.000246, 0.002021, 0.000522, 0.131566, 0.07524, 0.093835]
    vv: [-0.00025, 0.0003, -0.00015]
    vc: [0.0024, 0.0015, -0.0065]
    R: [0.0001, 0.0001, 0.0001]
    Q: [1e-07, 1e-07, 1e-07, 0.0001, 0.0001, 0.0001, 1e-07, 1e-07, 1e-07, 1e-07, 1e-07, 1e-07, 1e-07, 1e-07, 1e-07, 1e-07, 1e-08, 1e-08, 1e-08, 1e-08, 1e-08, 1e-08, 5e-07, 5e-07, 5e-07]
    P0: [0.0001, 0.0001, 0.0001, 0.0001, 0.0001, 0.0001, 1.2924025000000002e-07, 2.98425625e-08, 9.4575625e-09, 3.0608556250000006e-07, 3.782250000000001e-09, 2.5527756249999994e-07, 1.703025e-08, 0.0010818507722499997, 0.0003538161, 0.0005503129515625, 4e-06, 4e-06, 4e-06, 4e-06, 4e-06, 4e-06, 0.0001, 0.0001, 0.0001]
