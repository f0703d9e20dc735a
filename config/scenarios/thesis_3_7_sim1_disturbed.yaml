# thesis_3_7_sim1_disturbed: thesis 3.7.2.5.1 (2), "Simulation 1" WITH disturbances, Table 3.1
# (Figures 3.12-3.21): "10% parameter variation and measurement noise (N~(10e-4))".
# 2-DOF planar arm (3.28), horizontal (g = 0). Truth: theta = [1.0, 2.0] (3.29), vv = 0.065,
# vc = 0.013 (3.7.2.5). RK4 at Ts = 1 ms; computed torque (3.39) Kd = diag(14, 14),
# Kp = diag(49, 49); desired q_d = (0.5 sin t, 0.7 sin t); Te1 = 5 (q1 - 0.3), Te2 = 10 (q2 - 0.3).
# IEAOB-1: x0 "with disturbances" (theta 1.1, 2.2; vv 0.071; vc 0.014), R = diag(1e-4, 1e-4),
# Q and P0 of Table 3.1. Nicosia K1 = 20, K2 = 500; RTOB 500 rad/s; NDO L = 500.
#
# Values the thesis leaves unstated, chosen here:
# - "10% parameter variation" = the observers' assumed model is 1.1 x truth: theta [1.1, 2.2],
#   vv 0.071, vc 0.014 exactly as Table 3.1's disturbed x0 prints them (1.1 x 0.065 = 0.0715 and
#   1.1 x 0.013 = 0.0143, rounded by the table); the baselines use the same assumed values.
# - measurement noise: Gaussian, variance 1e-4 rad^2 on each encoder ("N~(10e-4)" read as
#   N(0, 1e-4), matching R = 1e-4 of Table 3.1); no quantization; seed 0.
# - duration 20 s; plant starts at rest at q = 0; one-sided walls at 0.3 rad, no damping;
#   RK4 with 2 substeps per period, T_c held (ZOH).
# Closed loops: every observer runs in its OWN closed loop (the controller (3.39) is fed by that
# observer, Figs 3.12, 3.16, 3.18, 3.20 show tracking per observer); all see the same noise.
description: "3.7 sim 1 with 10% parameter variation and noise N(0, 1e-4): IEAOB-1 vs Nicosia, RTOB, NDO"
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
  noise_var: 1.0e-4
desired:
  - {offset: 0.0, sines: [{amp: 0.5, freq: 1.0}]}
  - {offset: 0.0, sines: [{amp: 0.7, freq: 1.0}]}
controller:
  law: computed_torque
  Kp: [49.0, 49.0]
  Kd: [14.0, 14.0]
  tau_max: null
environment:
  - {type: spring_wall, stiffness: [5.0, 10.0], position: [0.3, 0.3], damping: 0.0, direction: 1}
estimators:
  ieaob1:
    kind: ieaob
    order: 1
    #   [q1,  q2,  qd1, qd2, th1, th2, vv1,   vv2,   vc1,   vc2,   Te1, Te2]   (Table 3.1, disturbed)
    x0: [0.0, 0.0, 0.0, 0.0, 1.1, 2.2, 0.071, 0.071, 0.014, 0.014, 0.0, 0.0]
    R: [1.0e-4, 1.0e-4]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.0025, 0.0025, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.5, 0.5]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 0.5, 0.5]
  nicosia:
    kind: nicosia
    K1: [20.0, 20.0]
    K2: [500.0, 500.0]
    theta: [1.1, 2.2]
    vv: [0.071, 0.071]
    vc: [0.014, 0.014]
  rtob:
    kind: rtob
    cutoff: 500.0
    theta: [1.1, 2.2]
    vv: [0.071, 0.071]
    vc: [0.014, 0.014]
  ndo:
    kind: ndo
    L: [500.0, 500.0]
    theta: [1.1, 2.2]
    vv: [0.071, 0.071]
    vc: [0.014, 0.014]
runner:
  divergence_bound: 50.0
  merge_gap_s: 0.0
