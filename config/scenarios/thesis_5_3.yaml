# thesis_5_3: thesis 5.3 "Experimental study of UD-IEAOB", Table 5.1 and Table 5.2 (Figures
# 5.1-5.8), here SIMULATED: the full 3-DOF Phantom Omni (3.40)-(3.44), IEAOB (standard form) vs
# UD-IEAOB (5.2). Desired q_d = 0.5 sin t on all three joints; Ts = 1 ms; computed torque (5.12)
# Kd = diag(80, 160, 160), Kp = diag(1600, 6400, 6400). IEAOB x0 = (q0 = first measurement, qd 0,
# theta of Table 5.1, friction of Table 5.1, Te 0), R = 1e-4 I, Q = diag(1e-7 x3 (q), 1e-4 x3 (qd),
# 1e-7 x10 (theta), 1e-8 x6 (friction), 5e-7 x3 (Te)), P0 = 1e-4 on all 25 states; the UD form
# starts from U0 = I, D0 = P0. Published (Table 5.2): IEAOB diverged at ~16 s, UD-IEAOB stable.
#
# Deliberate departures from Table 5.1 (the published values diverge here within ~1.2 s in both
# forms: see thesis_5_3_published):
# - P0 of theta and friction relative to their magnitudes: (0.25 theta_0)^2 for theta (a 25 %
#   prior standard deviation, consistent with Table 5.1 being ~20 % off the truth) and (2e-3)^2
#   for the six friction coefficients (they are ~1e-3 and the Table 5.1 guesses are off by up to
#   7e-3, sign included); q, qd, T_e keep 1e-4. Table 5.1's 1e-4 on theta entries of 1e-4..1e-1
#   is a prior std of 10-100x the values, and theta_hat leaves the physical region at once.
# - contact-aware T_e noise (eaob_teleop.estimation.contact), as 3.8.2.1 advises: Table 5.1's
#   5e-7 in free motion, 1000 in contact (the wall loads joint 2 with up to ~14 N m at ~17 N m/s,
#   which a random walk with Q = 5e-7 cannot follow, so theta absorbed it), theta/friction frozen
#   in contact; threshold 4 on the smoothed normalized innovation, T_e confirmation 0.01 N m.
# Everything else is Table 5.1. ud_ieaob1_rider runs the UD form passively on ieaob1's loop (the
# same measurements and torques), so the two forms can be compared sample by sample.
#
# Values the thesis leaves unstated, chosen here:
# - truth = the values the thesis' observers converged to (5.3 text): theta = (1.798e-3, 0.864e-3,
#   0.486e-3, 2.766e-3, 0.308e-3, 2.526e-3, 0.652e-3, 164.458e-3, 94.050e-3, 117.294e-3),
#   vv = (-1.55e-3, -1.7e-3, -0.7e-3), vc = (1.0e-3, 1.3e-3, 1.0e-3); the observers start from
#   Table 5.1 (about 20% off). State order [q(3), qd(3), theta(10), vv(3), vc(3), Te(3)].
# - the wall in joint space: "stiff wood ... around (0.5, -12.4, -3.8) cm". Inverse kinematics of
#   (3.41) gives q = (-0.0383, -0.1053, -0.0162) rad there; the surface is horizontal (y is
#   vertical and dy/dq1 = 0, dy/dq3 = L2 sin q3 ~ 0 there), so it loads joint 2: a one-sided wall
#   on joint 2 at q2 < -0.1053 rad (direction -1), stiffness 35 N m/rad (a ~2000 N/m surface
#   through (L1 cos q2)^2), damping 0.05 N m s/rad; joints 1 and 3 are free. With q_d2 = 0.5 sin t
#   the arm is in contact about 43% of each period.
# - encoder as thesis_3_8_2: quantization 4.12e-4 rad + Gaussian noise variance 1e-8 rad^2; seed 0.
# - duration 60 s (the thesis' IEAOB diverged at ~16 s); plant starts at rest at q = 0;
#   no torque saturation; RK4 with 2 substeps per period, T_c held (ZOH).
# Closed loops: ieaob1 (standard form) and ud_ieaob1 (form ud) each in their OWN closed loop
# (the thesis ran each on the device), same noise realization.
description: "5.3 (simulated): 3-DOF Phantom, 60 s, wall on joint 2; IEAOB-1 standard vs UD form (Table 5.1, P0 relative, contact-aware Q)"
type: single_arm
model: phantom_omni_3dof
dt: 0.001
duration_s: 60.0
seed: 0
plant:
  theta: [1.798e-3, 0.864e-3, 0.486e-3, 2.766e-3, 0.308e-3, 2.526e-3, 0.652e-3, 164.458e-3, 94.050e-3, 117.294e-3]
  vv: [-1.55e-3, -1.7e-3, -0.7e-3]
  vc: [1.0e-3, 1.3e-3, 1.0e-3]
  q0: [0.0, 0.0, 0.0]
  qd0: [0.0, 0.0, 0.0]
  substeps: 2
sensor:
  resolution: 4.12e-4
  noise_var: 1.0e-8
desired:
  - {offset: 0.0, sines: [{amp: 0.5, freq: 1.0}]}
  - {offset: 0.0, sines: [{amp: 0.5, freq: 1.0}]}
  - {offset: 0.0, sines: [{amp: 0.5, freq: 1.0}]}
controller:
  law: computed_torque
  Kp: [1600.0, 6400.0, 6400.0]
  Kd: [80.0, 160.0, 160.0]
  tau_max: null
environment:
  - {type: spring_wall, stiffness: [0.0, 35.0, 0.0], position: [0.0, -0.1053, 0.0], damping: [0.0, 0.05, 0.0],
     direction: [1, -1, 1]}
estimators:
  ieaob1:
    kind: ieaob
    order: 1
    form: standard
    x0: [0.0, 0.0, 0.0,  0.0, 0.0, 0.0,
         1.438e-3, 0.691e-3, 0.389e-3, 2.213e-3, 0.246e-3, 2.021e-3, 0.522e-3, 131.566e-3, 75.240e-3, 93.835e-3,
         -2.5e-4, 3.0e-4, -1.5e-4,  2.4e-3, 1.5e-3, -6.5e-3,
         0.0, 0.0, 0.0]
    R: [1.0e-4, 1.0e-4, 1.0e-4]
    Q: [1.0e-7, 1.0e-7, 1.0e-7,  1.0e-4, 1.0e-4, 1.0e-4,
        1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7,
        1.0e-8, 1.0e-8, 1.0e-8,  1.0e-8, 1.0e-8, 1.0e-8,
        5.0e-7, 5.0e-7, 5.0e-7]
    P0: [1.0e-4, 1.0e-4, 1.0e-4,  1.0e-4, 1.0e-4, 1.0e-4,
         1.292e-07, 2.984e-08, 9.458e-09, 3.061e-07, 3.782e-09, 2.553e-07, 1.703e-08, 1.082e-03, 3.538e-04, 5.503e-04,
         4.0e-6, 4.0e-6, 4.0e-6,  4.0e-6, 4.0e-6, 4.0e-6,
         1.0e-4, 1.0e-4, 1.0e-4]
    contact:
      q_te_free: [5.0e-7, 5.0e-7, 5.0e-7]
      q_te_contact: [1000.0, 1000.0, 1000.0]
      param_q_scale_contact: 0.0
      nis_threshold: 4.0
      nis_tau_s: 0.02
      te_threshold: [0.01, 0.01, 0.01]
      hold_s: 0.05
      min_contact_s: 0.05
      confirm_timeout_s: 0.3
      freeze_params: true
  ud_ieaob1:
    kind: ieaob
    order: 1
    form: ud
    x0: [0.0, 0.0, 0.0,  0.0, 0.0, 0.0,
         1.438e-3, 0.691e-3, 0.389e-3, 2.213e-3, 0.246e-3, 2.021e-3, 0.522e-3, 131.566e-3, 75.240e-3, 93.835e-3,
         -2.5e-4, 3.0e-4, -1.5e-4,  2.4e-3, 1.5e-3, -6.5e-3,
         0.0, 0.0, 0.0]
    R: [1.0e-4, 1.0e-4, 1.0e-4]
    Q: [1.0e-7, 1.0e-7, 1.0e-7,  1.0e-4, 1.0e-4, 1.0e-4,
        1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7,
        1.0e-8, 1.0e-8, 1.0e-8,  1.0e-8, 1.0e-8, 1.0e-8,
        5.0e-7, 5.0e-7, 5.0e-7]
    P0: [1.0e-4, 1.0e-4, 1.0e-4,  1.0e-4, 1.0e-4, 1.0e-4,
         1.292e-07, 2.984e-08, 9.458e-09, 3.061e-07, 3.782e-09, 2.553e-07, 1.703e-08, 1.082e-03, 3.538e-04, 5.503e-04,
         4.0e-6, 4.0e-6, 4.0e-6,  4.0e-6, 4.0e-6, 4.0e-6,
         1.0e-4, 1.0e-4, 1.0e-4]
    contact:
      q_te_free: [5.0e-7, 5.0e-7, 5.0e-7]
      q_te_contact: [1000.0, 1000.0, 1000.0]
      param_q_scale_contact: 0.0
      nis_threshold: 4.0
      nis_tau_s: 0.02
      te_threshold: [0.01, 0.01, 0.01]
      hold_s: 0.05
      min_contact_s: 0.05
      confirm_timeout_s: 0.3
      freeze_params: true
  ud_ieaob1_rider:
    loop: ieaob1
    kind: ieaob
    order: 1
    form: ud
    x0: [0.0, 0.0, 0.0,  0.0, 0.0, 0.0,
         1.438e-3, 0.691e-3, 0.389e-3, 2.213e-3, 0.246e-3, 2.021e-3, 0.522e-3, 131.566e-3, 75.240e-3, 93.835e-3,
         -2.5e-4, 3.0e-4, -1.5e-4,  2.4e-3, 1.5e-3, -6.5e-3,
         0.0, 0.0, 0.0]
    R: [1.0e-4, 1.0e-4, 1.0e-4]
    Q: [1.0e-7, 1.0e-7, 1.0e-7,  1.0e-4, 1.0e-4, 1.0e-4,
        1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7,
        1.0e-8, 1.0e-8, 1.0e-8,  1.0e-8, 1.0e-8, 1.0e-8,
        5.0e-7, 5.0e-7, 5.0e-7]
    P0: [1.0e-4, 1.0e-4, 1.0e-4,  1.0e-4, 1.0e-4, 1.0e-4,
         1.292e-07, 2.984e-08, 9.458e-09, 3.061e-07, 3.782e-09, 2.553e-07, 1.703e-08, 1.082e-03, 3.538e-04, 5.503e-04,
         4.0e-6, 4.0e-6, 4.0e-6,  4.0e-6, 4.0e-6, 4.0e-6,
         1.0e-4, 1.0e-4, 1.0e-4]
    contact:
      q_te_free: [5.0e-7, 5.0e-7, 5.0e-7]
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
  merge_gap_s: 0.0
