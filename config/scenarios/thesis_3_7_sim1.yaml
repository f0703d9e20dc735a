# thesis_3_7_sim1: thesis 3.7.2.5.1 "Simulation 1" without disturbances, Table 3.1 (Figures 3.2-3.11).
# 2-DOF planar arm (3.28), horizontal (g = 0), theta = [1.0, 2.0] (3.29), vv = 0.065, vc = 0.013
# (3.7.2.5); RK4 at Ts = 1 ms; computed torque (3.39) Kd = diag(14, 14), Kp = diag(49, 49);
# desired q_d = (0.5 sin t, 0.7 sin t); environment Te1 = 5 (q1 - 0.3), Te2 = 10 (q2 - 0.3).
# IEAOB-1 with x0 / R (clean) / Q / P0 of Table 3.1; Nicosia K1 = 20, K2 = 500 (3.35)-(3.36);
# RTOB cutoff 500 rad/s (3.37); NDO L = 500 (3.38).
#
# Values the thesis leaves unstated, chosen here:
# - duration 20 s (the figures span about 20 s); seed 0 (unused: no noise).
# - the environment is a one-sided wall: T_e = k (q - 0.3) while q > 0.3, else 0 (a spring that
#   pulled the arm in free motion would not be "contact"); no damping.
# - no measurement noise, ideal encoder ("without any disturbance").
# - the baselines assume the true theta / friction (clean case: no parameter variation).
# - plant starts at rest at q = 0 (3.7.2.5: "initial conditions ... set as 0").
# - RK4 with 2 substeps per 1 ms period, T_c held over the period (ZOH).
# Closed loops: every observer runs in its OWN closed loop (the controller (3.39) is fed by that
# observer's estimate), as the thesis shows position tracking per observer (Figs 3.2, 3.6, 3.8, 3.10).
description: "3.7 sim 1, no disturbances: IEAOB-1 vs Nicosia, RTOB, NDO on the planar 2-DOF arm (Table 3.1)"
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
  - {type: spring_wall, stiffness: [5.0, 10.0], position: [0.3, 0.3], damping: 0.0, direction: 1}
estimators:
  ieaob1:
    kind: ieaob
    order: 1
    #   [q1,  q2,  qd1, qd2, th1, th2, vv1,   vv2,   vc1,   vc2,   Te1, Te2]   (Table 3.1, clean)
    x0: [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 0.065, 0.065, 0.013, 0.013, 0.0, 0.0]
    R: [1.0e-7, 1.0e-7]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.0025, 0.0025, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.5, 0.5]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 0.5, 0.5]
  nicosia:
    kind: nicosia
    K1: [20.0, 20.0]
    K2: [500.0, 500.0]
    theta: [1.0, 2.0]
    vv: [0.065, 0.065]
    vc: [0.013, 0.013]
  rtob:
    kind: rtob
    cutoff: 500.0
    theta: [1.0, 2.0]
    vv: [0.065, 0.065]
    vc: [0.013, 0.013]
  ndo:
    kind: ndo
    L: [500.0, 500.0]
    theta: [1.0, 2.0]
    vv: [0.065, 0.065]
    vc: [0.013, 0.013]
runner:
  divergence_bound: 50.0
  merge_gap_s: 0.0
