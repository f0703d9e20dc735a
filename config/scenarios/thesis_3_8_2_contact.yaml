# thesis_3_8_2_contact: thesis_3_8_2 with contact-aware T_e process noise on the IEAOB-1.
# As published (thesis_3_8_2) the IEAOB-1 diverges at 7.5 s, after the first contact with the
# 80 N m/rad block at 5.75 s: Q = 5e-7 on T_e (Gamma Q Gamma^T = Q Ts^2 per step) cannot follow
# the contact torque. Here T_e's Q is 5e-7 in free motion and 1000 in contact, as decided by the
# observer's own detector (smoothed normalized innovation > 4, confirmed by |T_e_hat| > 0.02
# N m), parameters frozen in contact. Everything else is thesis_3_8_2 (Nicosia still diverges:
# its loop with K1 = 10, K2 = 50 and the 2x model is unstable, eigenvalues +11 +/- 88j).
#
# thesis_3_8_2: thesis 3.8.2 "Experiment 1: IEAOB-1 vs Nicosia observer & RTOB & NDO", Tables 3.3
# and 3.4 (Figures 3.30-3.38), here SIMULATED: Phantom Omni joint 1 alone (joints 2, 3 locked at
# 0), M1 qdd1 + Tf1 = Tc1 - Te1 (3.45). Truth (Table 3.3): M1 = 5.0e-3 kg m^2, vv1 = -1.5e-3,
# vc1 = 1.0e-3. Ts = 1 ms; computed torque (3.46) Kd = 80, Kp = 1600; desired
# q_d = 0.3 sin t + 0.4 sin(0.6 t + 1.45 pi). "50% parameter variation (larger than real values)":
# the observers assume M = 1.0e-2, vv = -3e-3, vc = 2.0e-3 (Table 3.4's x0: the truth is 50% of
# the model). IEAOB-1: x0 (-0.395, 0, 1e-2, -3e-3, 2e-3, 0), R = 1e-4,
# Q = diag(1e-7, 1e-4, 1e-7, 1e-7, 1e-8, 5e-7), P0 = 1e-4 I. Nicosia K1 = 10, K2 = 50;
# RTOB 50 rad/s; NDO L = 50. Published contacts: (5.7 s, 8.2 s) and (13.4 s, 16.5 s).
#
# Values the thesis leaves unstated, chosen here:
# - the wall in joint space: "stiff metal ... around (-3.2, 0, -3.9) cm". With q2 = q3 = 0 the
#   tool is at x = -L1 sin q1, z = L1 cos q1 - L4 (3.41), so x = -3.2 cm gives
#   q1 = asin(0.032 / 0.13335) = 0.2423 rad, and then z = -3.89 cm, matching the stated -3.9 cm.
#   A one-sided wall at q1 > 0.2423 rad: the desired trajectory crosses it at 5.75 s -> 8.26 s
#   and 13.42 s -> 16.24 s, i.e. near the published contacts.
# - wall stiffness 80 N m/rad (a ~4500 N/m surface at the 0.13 m lever arm), damping
#   0.1 N m s/rad (zeta ~ 0.08), both chosen; no torque saturation (none stated).
# - encoder: quantization 4.12e-4 rad (the stated 0.055 mm resolution over L1 = 0.13335 m) plus
#   Gaussian noise of variance 1e-8 rad^2; seed 0.
# - the baselines assume the same 2x model as the IEAOB's x0 (theta 1e-2, vv -3e-3, vc 2e-3).
# - duration 20 s; the plant starts at rest at q = q_d(0) = -0.395 rad (= x0's q);
#   RK4 with 2 substeps per period, T_c held (ZOH).
# Closed loops: every observer runs in its OWN closed loop (controller (3.46) fed by it), as
# the thesis ran each on the device (Figures 3.30, 3.33, 3.35, 3.37); same noise for all.
description: "3.8.2 (simulated) with contact-aware T_e noise on the IEAOB-1 (vs Nicosia, RTOB, NDO)"
type: single_arm
model: rotary_1dof
dt: 0.001
duration_s: 20.0
seed: 0
plant:
  theta: [5.0e-3]
  vv: [-1.5e-3]
  vc: [1.0e-3]
  q0: [-0.395]
  qd0: [0.0]
  substeps: 2
sensor:
  resolution: 4.12e-4
  noise_var: 1.0e-8
desired:
  - {offset: 0.0, sines: [{amp: 0.3, freq: 1.0}, {amp: 0.4, freq: 0.6, phase_pi: 1.45}]}
controller:
  law: computed_torque
  Kp: [1600.0]
  Kd: [80.0]
  tau_max: null
environment:
  - {type: spring_wall, stiffness: [80.0], position: [0.2423], damping: [0.1], direction: [1]}
estimators:
  ieaob1:
    kind: ieaob
    order: 1
    #   [q,      qd,  M,      vv,      vc,     Te]   (Table 3.4)
    x0: [-0.395, 0.0, 1.0e-2, -3.0e-3, 2.0e-3, 0.0]
    R: [1.0e-4]
    Q: [1.0e-7, 1.0e-4, 1.0e-7, 1.0e-7, 1.0e-8, 5.0e-7]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4]
    contact:
      q_te_free: [5.0e-7]
      q_te_contact: [1000.0]
      param_q_scale_contact: 0.0
      nis_threshold: 4.0
      nis_tau_s: 0.02
      te_threshold: [0.02]
      hold_s: 0.05
      min_contact_s: 0.05
      confirm_timeout_s: 0.3
      freeze_params: true
  nicosia:
    kind: nicosia
    K1: [10.0]
    K2: [50.0]
    theta: [1.0e-2]
    vv: [-3.0e-3]
    vc: [2.0e-3]
  rtob:
    kind: rtob
    cutoff: 50.0
    theta: [1.0e-2]
    vv: [-3.0e-3]
    vc: [2.0e-3]
  ndo:
    kind: ndo
    L: [50.0]
    theta: [1.0e-2]
    vv: [-3.0e-3]
    vc: [2.0e-3]
runner:
  divergence_bound: 3.2
  merge_gap_s: 0.0
