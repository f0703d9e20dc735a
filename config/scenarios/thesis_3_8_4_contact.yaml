# thesis_3_8_4_contact: thesis_3_8_4 with contact-aware T_e process noise on the three IEAOBs.
# As published (thesis_3_8_4) every IEAOB diverges within 4-6 s of the first 0.8 N m step: the
# T_e chain's Q (5e-7 / 1e-6 / 1e-8) enters as Gamma Q Gamma^T = Q Ts^2 per step, a random walk
# far too slow for a 0.8 N m step on a 5e-3 kg m^2 joint (160 rad/s^2), so the parameters absorb
# it and the computed-torque loop fed by the estimate runs away. Here the chain's Q is the
# table's in "free" phases and 1000 on every chain state while the observer's own detector
# (smoothed normalized innovation > 4, confirmed by |T_e_hat| > 0.02 N m) says a torque acts;
# parameters are frozen meanwhile. Everything else is thesis_3_8_4.
#
# thesis_3_8_4: thesis 3.8.4 "Experiment 3: IEAOB-N vs IEAOB-1", Table 3.5 (Figures 3.41-3.42),
# here SIMULATED: Phantom Omni joint 1 alone (3.45), an ACTIVE square-wave torque "with an
# amplitude 0.8 N m for 60% and amplitude 0 N m for 40%". Controller as Experiment 1
# (computed torque (3.46), Kd = 80, Kp = 1600); desired q_d = 0.5 sin t; Ts = 1 ms.
# IEAOB-1/2/3 of Table 3.5: x0 (0.032, 0, 1e-2, -3e-3, 2e-3, 0[, 0[, 0]]), R = 1e-4,
# Q1 = diag(1e-7, 1e-4, 1e-7, 1e-7, 1e-8, 5e-7), Q2 = (.., 1e-6, 1e-8), Q3 = (.., 1e-6, 1e-8, 1e-8),
# P0 = 1e-4 on every state. State order [q, qd, M, vv, vc, Te, Te', Te''].
#
# Values the thesis leaves unstated, chosen here:
# - truth: Table 3.3's M = 5.0e-3, vv = -1.5e-3, vc = 1.0e-3 (the text says the parameters were
#   "selected to the ones identified by IEAOB-1 in the first experiment", ~(5e-3, -1.55e-3, 1e-3);
#   the observers still start from Table 3.5's x0, i.e. the 2x model of Experiment 1).
# - square-wave period 5 s (not stated), starting at t = 2 s: T_e = 0.8 N m during
#   [2, 5), [7, 10), [12, 15), [17, 20) s, 0 otherwise; duration 20 s.
# - plant starts at rest at q = 0.032 rad (x0's q, the device's rest position), so there is a
#   short initial transient onto q_d(0) = 0.
# - encoder as thesis_3_8_2: quantization 4.12e-4 rad + Gaussian noise variance 1e-8 rad^2; seed 0.
# - no torque saturation; RK4 with 2 substeps per period, T_c held (ZOH).
# Closed loops: IEAOB-1, -2, -3 each in their OWN closed loop (Figures 3.41a/b show the tracking
# of each); same noise realization for all.
description: "3.8.4 (simulated) with contact-aware T_e noise: IEAOB-1/2/3 stable against the 0.8 N m square wave"
type: single_arm
model: rotary_1dof
dt: 0.001
duration_s: 20.0
seed: 0
plant:
  theta: [5.0e-3]
  vv: [-1.5e-3]
  vc: [1.0e-3]
  q0: [0.032]
  qd0: [0.0]
  substeps: 2
sensor:
  resolution: 4.12e-4
  noise_var: 1.0e-8
desired:
  - {offset: 0.0, sines: [{amp: 0.5, freq: 1.0}]}
controller:
  law: computed_torque
  Kp: [1600.0]
  Kd: [80.0]
  tau_max: null
environment:
  - {type: square_wave, level: [0.8], duty: 0.6, period: 5.0, start: 2.0}
estimators:
  ieaob1:
    kind: ieaob
    order: 1
    #   [q,     qd,  M,      vv,      vc,     Te]
    x0: [0.032, 0.0, 1.0e-2, -3.0e-3, 2.0e-3, 0.0]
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
  ieaob2:
    kind: ieaob
    order: 2
    #   [q,     qd,  M,      vv,      vc,     Te,  Te']
    x0: [0.032, 0.0, 1.0e-2, -3.0e-3, 2.0e-3, 0.0, 0.0]
    R: [1.0e-4]
    Q: [1.0e-7, 1.0e-4, 1.0e-7, 1.0e-7, 1.0e-8, 1.0e-6, 1.0e-8]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4]
    contact:
      q_te_free: [1.0e-6, 1.0e-8]
      q_te_contact: [1000.0, 1000.0]
      param_q_scale_contact: 0.0
      nis_threshold: 4.0
      nis_tau_s: 0.02
      te_threshold: [0.02]
      hold_s: 0.05
      min_contact_s: 0.05
      confirm_timeout_s: 0.3
      freeze_params: true
  ieaob3:
    kind: ieaob
    order: 3
    #   [q,     qd,  M,      vv,      vc,     Te,  Te', Te'']
    x0: [0.032, 0.0, 1.0e-2, -3.0e-3, 2.0e-3, 0.0, 0.0, 0.0]
    R: [1.0e-4]
    Q: [1.0e-7, 1.0e-4, 1.0e-7, 1.0e-7, 1.0e-8, 1.0e-6, 1.0e-8, 1.0e-8]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4]
    contact:
      q_te_free: [1.0e-6, 1.0e-8, 1.0e-8]
      q_te_contact: [1000.0, 1000.0, 1000.0]
      param_q_scale_contact: 0.0
      nis_threshold: 4.0
      nis_tau_s: 0.02
      te_threshold: [0.02]
      hold_s: 0.05
      min_contact_s: 0.05
      confirm_timeout_s: 0.3
      freeze_params: true
runner:
  divergence_bound: 3.2
  merge_gap_s: 0.0
