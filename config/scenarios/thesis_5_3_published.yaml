# thesis_5_3_published: thesis_5_3 with Table 5.1 EXACTLY (P0 = 1e-4 on every state, no
# contact-aware Q). Kept to document what the published tuning does in this simulation: both
# forms diverge, at the same instant (about 1.2 s): P0 = 1e-4 on theta entries of 1e-4..1e-1
# (a prior standard deviation of 0.01, 10-100x the values) lets the first updates drive theta_hat
# to non-physical values (M(q) indefinite), and the computed-torque loop (5.12) then blows up.
# The thesis reports the standard form diverging at ~16 s and the UD form stable (Table 5.2); in
# double precision the two forms are the same filter (they agree to ~1e-12 until the blow-up),
# so the thesis' difference is an effect of its implementation's arithmetic, not of the
# algorithm. thesis_5_3 is the stable configuration.
#
# thesis 5.3 "Experimental study of UD-IEAOB", Table 5.1 and Table 5.2 (Figures
# 5.1-5.8), here SIMULATED: the full 3-DOF Phantom Omni (3.40)-(3.44), IEAOB (standard form) vs
# UD-IEAOB (5.2). Desired q_d = 0.5 sin t on all three joints; Ts = 1 ms; computed torque (5.12)
# Kd = diag(80, 160, 160), Kp = diag(1600, 6400, 6400). IEAOB x0 = (q0 = first measurement, qd 0,
# theta of Table 5.1, friction of Table 5.1, Te 0), R = 1e-4 I, Q = diag(1e-7 x3 (q), 1e-4 x3 (qd),
# 1e-7 x10 (theta), 1e-8 x6 (friction), 5e-7 x3 (Te)), P0 = 1e-4 on all 25 states; the UD form
# starts from U0 = I, D0 = P0. Published (Table 5.2): IEAOB diverged at ~16 s, UD-IEAOB stable.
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
# - duration 5 s here (both diverge near 1.2 s); plant starts at rest at q = 0;
#   no torque saturation; RK4 with 2 substeps per period, T_c held (ZOH).
# Closed loops: ieaob1 (standard form) and ud_ieaob1 (form ud) each in their OWN closed loop
# (the thesis ran each on the device), same noise realization.
description: "5.3 with Table 5.1 exactly (P0 1e-4, fixed Q): both forms diverge together (documents the published tuning)"
type: single_arm
model: phantom_omni_3dof
dt: 0.001
duration_s: 5.0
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
    P0: 1.0e-4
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
    P0: 1.0e-4
runner:
  divergence_bound: 3.2
  merge_gap_s: 0.0
