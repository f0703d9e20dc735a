# thesis_3_7_sim2: thesis 3.7.2.5.2 "Simulation 2: IEAOB-1 vs IEAOB-N", Table 3.2 (Figures 3.22-3.27).
# 2-DOF planar arm (3.28), horizontal; truth theta = [1.0, 2.0], vv = 0.065, vc = 0.013; RK4 at
# 1 ms; controller (3.39) and desired trajectory as Simulation 1 (Kd 14, Kp 49; 0.5 sin t,
# 0.7 sin t). "No parameter variation ... and measurement noise": the IEAOB estimates the
# external force only (no theta / friction states: estimate_theta false, estimate_friction false,
# the true theta and friction are given to it as fixed values). Environment: "a pulse signal with
# a period of 10 seconds and peak values of 3 N m ... on both link-1 and link-2". R = 1e-7;
# Q / P0 of Table 3.2: 1e-10 / 1e-4 on q, qd and 0.5 / 0.5 on every T_e-chain state.
#
# Values the thesis leaves unstated, chosen here:
# - pulse duty cycle 50 %, first pulse at t = 2.5 s (so the observers start in free motion):
#   T_e = 3 N m on both joints during [2.5, 7.5) s and [12.5, 17.5) s, 0 otherwise.
# - no wall (the pulse is the only environment); no measurement noise, ideal encoder.
# - duration 20 s; plant starts at rest at q = 0; x0 = 0 (q replaced by the first measurement);
#   seed 0 (unused); RK4 with 2 substeps per period, T_c held (ZOH).
# Closed loops: IEAOB-1, -2, -3 each in their OWN closed loop (Figures 3.22/3.24/3.26 show the
# tracking of each); state order [q1 q2 qd1 qd2 Te1 Te2 (Te1' Te2') (Te1'' Te2'')].
description: "3.7 sim 2: IEAOB-1/2/3 order comparison, external force only, 3 N m pulse train (Table 3.2)"
type: single_arm
model: planar_2dof
dt: 0.001
duration_s: 20.0
seed: 0
plant:
  theta: [1.0, 2.0]
  vv: [0.065, 0.065]
  vc: [0.013, 0.013]
  q0: [0.0, 0.0]
  qd0: [0.0, 0.0]
  substeps: 2
sensor:
  resolution: null
  noise_var: 0.0
desired:
  - {offset: 0.0, sines: [{amp: 0.5, freq: 1.0}]}
  - {offset: 0.0, sines: [{amp: 0.7, freq: 1.0}]}
controller:
  law: computed_torque
  Kp: [49.0, 49.0]
  Kd: [14.0, 14.0]
  tau_max: null
environment:
  - {type: pulse, peak: [3.0, 3.0], period: 10.0, duty: 0.5, start: 2.5}
estimators:
  ieaob1:
    kind: ieaob
    order: 1
    estimate_theta: false
    estimate_friction: false
    theta: [1.0, 2.0]
    vv: [0.065, 0.065]
    vc: [0.013, 0.013]
    x0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    R: [1.0e-7, 1.0e-7]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.5, 0.5]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 0.5, 0.5]
  ieaob2:
    kind: ieaob
    order: 2
    estimate_theta: false
    estimate_friction: false
    theta: [1.0, 2.0]
    vv: [0.065, 0.065]
    vc: [0.013, 0.013]
    x0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    R: [1.0e-7, 1.0e-7]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.5, 0.5, 0.5, 0.5]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 0.5, 0.5, 0.5, 0.5]
  ieaob3:
    kind: ieaob
    order: 3
    estimate_theta: false
    estimate_friction: false
    theta: [1.0, 2.0]
    vv: [0.065, 0.065]
    vc: [0.013, 0.013]
    x0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    R: [1.0e-7, 1.0e-7]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
runner:
  divergence_bound: 50.0
  merge_gap_s: 0.0
