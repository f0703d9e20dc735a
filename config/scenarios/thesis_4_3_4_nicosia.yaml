# thesis_4_3_4_nicosia: thesis 4.3.4.3, the Nicosia observer based scheme of Figures 4.13-4.14,
# Table 4.1 (K1 = diag(20, 20), K2 = diag(200, 200) for master and slave), SIMULATED: everything
# as thesis_4_3_4.yaml (clean case: plants, operator, walls, gains (4.8)-(4.10), 12 s, seed 0),
# except the observers: Nicosia (3.35)-(3.36) with the true theta = (1.0, 2.0) (no adaptation;
# the clean case has no parameter variation).
description: "4.3.4 comparison (simulated): thesis_4_3_4 with Nicosia observers (K1 = 20, K2 = 200) on both sides"
type: bilateral
model: planar_2dof
dt: 0.001
duration_s: 12.0
seed: 0
plant:
  substeps: 2
  master: {theta: [1.0, 2.0], q0: [0.0, 0.0]}
  slave: {theta: [1.0, 2.0], q0: [0.0, 0.0]}
sensor:
  master: {resolution: null, noise_var: 0.0}
  slave: {resolution: null, noise_var: 0.0}
operator: {type: filtered_step, amplitude: [2.0, 2.0], omega: 2.0, space: task}
environment:
  - {type: task_space_wall, normal: [1.0, 0.0], point: [1.0, 0.0], stiffness: 5.0}
  - {type: task_space_wall, normal: [0.0, 1.0], point: [0.0, 1.0], stiffness: 5.0}
controller:
  type: force_position
  master: {Kf: [0.5, 0.5], Kfi: [1.4, 1.4], Kv: [200.0, 200.0], Kp: [5000.0, 5000.0]}
  slave: {Kv: [40.0, 40.0], Kp: [400.0, 400.0]}
channel: null
estimators:
  master: {kind: nicosia, K1: [20.0, 20.0], K2: [200.0, 200.0], theta: [1.0, 2.0]}
  slave: {kind: nicosia, K1: [20.0, 20.0], K2: [200.0, 200.0], theta: [1.0, 2.0]}
runner:
  divergence_bound: 50.0
