# thesis_3_7_sim2_smooth: a variant of thesis 3.7.2.5.2 (Table 3.2) with a SMOOTH active torque,
# where a higher-order Gauss-Markov chain (3.14) can actually help: T_e = 0.5 * 3 (1 - cos(2 pi t / 10))
# N m on both links (raised cosine, peak 3 N m, period 10 s, the pulse's peak and period).
# Not a thesis figure: an extension. Plant, controller (3.39), desired trajectory, R as
# thesis_3_7_sim2; external force only (estimate_theta false, estimate_friction false; true theta
# and friction given as fixed values).
#
# Values chosen here:
# - process noise only on the LAST state of each T_e chain: Q = 0.5 on T_e (IEAOB-1), on T_e'
#   (IEAOB-2), on T_e'' (IEAOB-3), and 0 on the other T_e-chain states, so each observer models
#   T_e as an N-fold integrated white noise (Table 3.2 puts 0.5 on every chain state instead).
#   q, qd keep 1e-10; P0 as Table 3.2 (1e-4 on q, qd; 0.5 on the chain).
# - truth contact (for te_rmse_contact) wherever |T_e| > 0.05 N m; duration 20 s (two periods);
#   no noise; seed 0 (unused); plant starts at rest at q = 0; RK4 with 2 substeps (ZOH T_c).
# Closed loops: IEAOB-1, -2, -3 each in their OWN closed loop.
description: "3.7 sim 2 variant: IEAOB-1/2/3 on a raised-cosine torque (peak 3 N m, 10 s), Q on the last chain state"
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
  - {type: raised_cosine, peak: [3.0, 3.0], period: 10.0, start: 0.0, contact_threshold: 0.05}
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
    #  [q1,      q2,      qd1,     qd2,     Te1, Te2]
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
    #  [q1,      q2,      qd1,     qd2,     Te1, Te2, Te1', Te2']
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.0, 0.0, 0.5, 0.5]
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
    #  [q1,      q2,      qd1,     qd2,     Te1, Te2, Te1', Te2', Te1'', Te2'']
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.0, 0.0, 0.0, 0.0, 0.5, 0.5]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
runner:
  divergence_bound: 50.0
  merge_gap_s: 0.0
