# phantom_3dof_delayed: beyond the thesis (5.4.3 locked joint 2 for computing cost): the
# thesis_5_4_3 setup on all three joints of the simulated Phantom Omni (phantom_omni_3dof,
# (3.40)-(3.44)), two 25-state IEAOB-1 (state [q(3), qd(3), theta(10), vv(3), vc(3), Te(3)]),
# delay law (4.27), P+d reading, Km = Ks = 0.8 I, Pm = Ps = 2.0 I, delays uniform [0.04, 0.2] s
# both ways (one draw held 0.02 s, FIFO, as thesis_5_4_3), the block at (-4.8, -1.1, 1.5) cm.
# Settings from the stable single-arm thesis_5_3: truth = the converged values of 5.3 (theta =
# (1.798e-3, 0.864e-3, 0.486e-3, 2.766e-3, 0.308e-3, 2.526e-3, 0.652e-3, 164.458e-3, 94.050e-3,
# 117.294e-3), vv = (-1.55e-3, -1.7e-3, -0.7e-3), vc = (1.0e-3, 1.3e-3, 1.0e-3)) on both devices;
# the master's observer starts at the truth, the slave's at Table 5.1's values (about 20 % off);
# P0 of theta and friction relative to the magnitudes ((0.25 theta_0)^2, (2e-3)^2); Q = 1e-7 (q),
# 1e-4 (qd), 1e-7 (theta), 1e-8 (friction); R = 1e-4 I. T_e noise: on the slave contact-aware
# (1e-6 free, 1000 in contact, parameters frozen in contact, threshold 4 on the smoothed NIS,
# confirmation 0.01 N m), on the master (the hand always acts) a fixed 1000.
# Unstated, chosen here: impedance hand K_h = 1 N m/rad, B_h = 0.03 N m s/rad toward
# q1_int = 0.35 - 0.35 cos(2 pi t / 3), q2_int = 0, q3_int = 0.3 - 0.3 cos(2 pi t / 3) (q2 kept
# near 0: M is positive definite only for |q2 - q3| < 1.1); block: plane x = -0.048 m, wall in
# x < -0.048, 1000 N/m, 1 N s/m; encoders 4.12e-4 rad + N(0, 1e-8); 12 s; seed 0; bound 3.2 rad.
description: "beyond the thesis: 5.4.3 on the full 3-DOF Phantom pair, two 25-state IEAOB-1, delays [0.04, 0.2] s"
type: bilateral
model: phantom_omni_3dof
dt: 0.001
duration_s: 12.0
seed: 0
plant:
  substeps: 2
  master: {theta: [1.798e-3, 0.864e-3, 0.486e-3, 2.766e-3, 0.308e-3, 2.526e-3, 0.652e-3, 164.458e-3, 94.050e-3, 117.294e-3],
           vv: [-1.55e-3, -1.7e-3, -0.7e-3], vc: [1.0e-3, 1.3e-3, 1.0e-3]}
  slave: {theta: [1.798e-3, 0.864e-3, 0.486e-3, 2.766e-3, 0.308e-3, 2.526e-3, 0.652e-3, 164.458e-3, 94.050e-3, 117.294e-3],
          vv: [-1.55e-3, -1.7e-3, -0.7e-3], vc: [1.0e-3, 1.3e-3, 1.0e-3]}
sensor:
  master: {resolution: 4.12e-4, noise_var: 1.0e-8}
  slave: {resolution: 4.12e-4, noise_var: 1.0e-8}
operator:
  type: impedance_hand
  stiffness: [1.0, 1.0, 1.0]
  damping: [0.03, 0.03, 0.03]
  intended:
    - {offset: 0.35, sines: [{amp: -0.35, freq: 2.0943951, phase_pi: 0.5}]}
    - {offset: 0.0, sines: []}
    - {offset: 0.3, sines: [{amp: -0.3, freq: 2.0943951, phase_pi: 0.5}]}
environment:
  - {type: task_space_wall, normal: [-1.0, 0.0, 0.0], point: [-0.048, -0.011, 0.015], stiffness: 1000.0, damping: 1.0}
controller:
  type: delayed_force_position
  variant: pd
  Km: [0.8, 0.8, 0.8]
  Pm: [2.0, 2.0, 2.0]
  Ks: [0.8, 0.8, 0.8]
  Ps: [2.0, 2.0, 2.0]
channel:
  forward: {delay: {type: uniform, min: 0.04, max: 0.2, hold_s: 0.02}}
  backward: {delay: {type: uniform, min: 0.04, max: 0.2, hold_s: 0.02}}
estimators:
  master:
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         1.798e-3, 0.864e-3, 0.486e-3, 2.766e-3, 0.308e-3, 2.526e-3, 0.652e-3, 164.458e-3, 94.050e-3, 117.294e-3,
         -1.55e-3, -1.7e-3, -0.7e-3, 1.0e-3, 1.3e-3, 1.0e-3, 0.0, 0.0, 0.0]
    R: [1.0e-4, 1.0e-4, 1.0e-4]
    Q: [1.0e-7, 1.0e-7, 1.0e-7, 1.0e-4, 1.0e-4, 1.0e-4,
        1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7,
        1.0e-8, 1.0e-8, 1.0e-8, 1.0e-8, 1.0e-8, 1.0e-8, 1000.0, 1000.0, 1000.0]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4,
         2.02e-07, 4.67e-08, 1.48e-08, 4.78e-07, 5.9e-09, 3.99e-07, 2.66e-08, 1.69e-03, 5.53e-04, 8.6e-04,
         4.0e-6, 4.0e-6, 4.0e-6, 4.0e-6, 4.0e-6, 4.0e-6, 1.0e-4, 1.0e-4, 1.0e-4]
  slave:
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         1.438e-3, 0.691e-3, 0.389e-3, 2.213e-3, 0.246e-3, 2.021e-3, 0.522e-3, 131.566e-3, 75.240e-3, 93.835e-3,
         -2.5e-4, 3.0e-4, -1.5e-4, 2.4e-3, 1.5e-3, -6.5e-3, 0.0, 0.0, 0.0]
    R: [1.0e-4, 1.0e-4, 1.0e-4]
    Q: [1.0e-7, 1.0e-7, 1.0e-7, 1.0e-4, 1.0e-4, 1.0e-4,
        1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7,
        1.0e-8, 1.0e-8, 1.0e-8, 1.0e-8, 1.0e-8, 1.0e-8, 5.0e-7, 5.0e-7, 5.0e-7]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4,
         1.292e-07, 2.984e-08, 9.458e-09, 3.061e-07, 3.782e-09, 2.553e-07, 1.703e-08, 1.082e-03, 3.538e-04, 5.503e-04,
         4.0e-6, 4.0e-6, 4.0e-6, 4.0e-6, 4.0e-6, 4.0e-6, 1.0e-4, 1.0e-4, 1.0e-4]
    contact:
      q_te_free: [1.0e-6, 1.0e-6, 1.0e-6]
      q_te_contact: [1000.0, 1000.0, 1000.0]
      param_q_scale_contact: 0.0
      nis_threshold: 4.0
      nis_tau_s: 0.02
      te_threshold: [0.01, 0.01, 0.01]
      hold_s: 0.05
      min_contact_s: 0.05
      confirm_timeout_s: 0.3
      freeze_params: true
runner:
  divergence_bound: 3.2
