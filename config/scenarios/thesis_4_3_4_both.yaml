# thesis_4_3_4_both: thesis 4.3.4.3, EAOB force-position (4.8)-(4.10) with 20 % parameter variation
# and measurement noise N(0, 1e-5), Table 4.4, Figures 4.11-4.12, SIMULATED: truth theta = (1.0, 2.0),
# EAOBs start at (1.2, 2.4); master Kf = 2.0 (the noise gain set).
# Two planar 2-DOF arms (4.3.4.1: theta = (1.0, 2.0), l1 = l2 = 1, no friction), at rest at q = 0.
# Operator: f_h1 = f_h2 = 2 N steps in task space through 4 / (s^2 + 4 s + 4), T_h = J^T f_h.
# Slave environment: f_e1 = 5 (Z_s1 - 1.0), f_e2 = 5 (Z_s2 - 1.0), one-sided task-space walls.
# Master force controller (4.8a)-(4.9) Kf = 2.0, Kfi = 1.4, Kv = 200, Kp = 5000 (the garbled gain
# names mapped by position, see eaob_teleop.control.force_position); slave PD (4.10) Kv = 40,
# Kp = 400. Ts = 1 ms.
#
# EAOB on both sides = kind ieaob_zoh with estimate_friction false, state [q(2), qd(2), theta(2),
# T_e(2)]: the EAOB (4.16) discretized with the exact ZOH position prediction
# q + qd Ts + Ts^2/2 qdd (eaob_teleop.estimation.ieaob_zoh). The printed Euler step (3.27a),
# kind ieaob, diverges in this DOB loop within 0.13 s (--set estimators.master.kind=ieaob
# --set estimators.slave.kind=ieaob; README "Findings" 4.3.4 has the evidence).
# Table 4.4 is read in the order its x0 fixes, [q, qd, theta, f]: x0 puts theta = (1.2, 2.4) at
# entries 5-6, so entries 5-6 of Q and P0 are theta's and 7-8 f's (the printed state list (4.15)
# says [q, qd, f, theta]; read that way (theta Q 0.025, f Q 0.3 on the master) the loop is stable
# but does not settle: |T_h - T_e| swings 2-5 N m over 12 s). Master as Table 4.1
# (Q_theta = 0.3, Q_f = 0.025, P0 1.0 / 1e-2); slave Q_theta = 0.55, Q_f = (0.08, 0.7), P0 = 1.0;
# q/qd: Q = 1e-10, P0 = 1e-4; R = 1e-5 both.
# The thesis' f is a Cartesian force; our T_e state is the joint torque J^T f, the same order of
# magnitude on this 1 m arm; the law recovers f_e from the slave's T_e_hat by damped least
# squares (reflection: task).
#
# Values the thesis leaves unstated, chosen here:
# - duration 12 s; seed 0; encoder noise N(0, 1e-5) rad^2 on every joint (variance, as R), no quantization.
# - Z_s = fk(q_s) = (x, y) of the tip; at q = 0 the tip is at (2, 0), so the wall f_e1 already
#   pushes with 5 N at the start (the thesis states no other frame). The start is the stretched,
#   singular pose, unstable under the force loop (joint stiffness eigenvalues -13.1, -1.9 N m/rad):
#   the pair leaves it within ~1 s (Findings).
# - RK4 with 2 substeps per period, torque held (ZOH); no torque limit.
#
# Measured (tests in test/sim/test_thesis_bilateral_434.py): the PI force loop
# (4.9b) closes through the slave EAOB's force estimate, which (theta fixed) is a 3rd-order
# low-pass at (Q_f / (M^2 R))^(1/6) (8.5-14 rad/s Table 4.1, 2-5 rad/s Tables 4.3/4.4); a 1-DOF
# linearization (M = 9, joint wall stiffness k = J^T diag(5, 5) J, up to 24 N m/rad at the contact
# pose) is stable with the TRUE forces but unstable from k ~ 3-6 N m/rad through the estimate, for
# every scaling of Q (1e-3 .. 1e6; the unstable pole sits near (0.4 + 1j) w_o): Kf k = 12 (Kf 0.5)
# or 48 (Kf 2) against a gain margin of ~3. The clean file stays bounded only through the theta
# states (theta fixed at the truth it diverges at 2.54 s).
# R = 1e-5 is Table 4.4's own value. Not reached: diverges at 0.04 s, the mechanism of
# thesis_4_3_4_noise.yaml (noise x Kf Kp M = 9e4 N m per N m of force-estimate error, plus the
# force loop above).
description: "4.3.4 (simulated): EAOB force-position, Table 4.4 (20 % parameter variation + noise N(0, 1e-5), Kf = 2)"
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
  master: {resolution: null, noise_var: 1.0e-5}
  slave: {resolution: null, noise_var: 1.0e-5}
operator: {type: filtered_step, amplitude: [2.0, 2.0], omega: 2.0, space: task}
environment:
  - {type: task_space_wall, normal: [1.0, 0.0], point: [1.0, 0.0], stiffness: 5.0}
  - {type: task_space_wall, normal: [0.0, 1.0], point: [0.0, 1.0], stiffness: 5.0}
controller:
  type: force_position
  master: {Kf: [2.0, 2.0], Kfi: [1.4, 1.4], Kv: [200.0, 200.0], Kp: [5000.0, 5000.0]}
  slave: {Kv: [40.0, 40.0], Kp: [400.0, 400.0]}
channel: null
estimators:
  master:
    kind: ieaob_zoh
    order: 1
    estimate_friction: false
    x0: [0.0, 0.0, 0.0, 0.0, 1.2, 2.4, 0.0, 0.0]
    R: [1.0e-5, 1.0e-5]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.3, 0.3, 0.025, 0.025]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0, 1.0, 1.0e-2, 1.0e-2]
  slave:
    kind: ieaob_zoh
    order: 1
    estimate_friction: false
    x0: [0.0, 0.0, 0.0, 0.0, 1.2, 2.4, 0.0, 0.0]
    R: [1.0e-5, 1.0e-5]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.55, 0.55, 0.08, 0.7]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0, 1.0, 1.0, 1.0]
runner:
  divergence_bound: 50.0
