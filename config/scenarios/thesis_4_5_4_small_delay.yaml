# thesis_4_5_4_small_delay: thesis 4.5.4.1 "IEAOB based teleoperation approach in the presence of
# small time-varying delays", Table 4.6, Figures 4.27-4.32, SIMULATED. Two planar 2-DOF arms
# (4.3.4.1: theta = (1.0, 2.0), l1 = l2 = 1) with friction (4.25) vc = 0.013, vv = 0.065 on both
# joints of both devices, at rest at q = 0. Operator (force source, joint space):
# T_h1 = sin t + |sin t|, T_h2 = 0.5 (sin t + |sin t|). Slave environment: one-sided walls
# T_e = 20 (q_s - 0.3) on both joints. Delay law (4.27) with Km = Ks = diag(0.9, 0.9),
# Pm = Ps = diag(1.4, 0.9); delays random in [0.05, 0.35] s in both channels. Ts = 1 ms.
# IEAOB-1 on both sides, state [q(2), qd(2), theta(2), vv(2), vc(2), Te(2)] (the table's friction
# entries (vv1, vc1, vv2, vc2) = (0.065, 0.013, 0.065, 0.013) reordered to vv, vc):
#   master x0 = truth (theta 1, 2; vv 0.065; vc 0.013), R = 1e-7;
#   slave  x0 = 1.2 x truth (theta 1.2, 2.4; vv 0.078; vc 0.0156), R = 1e-4;
#   Q = diag(1e-10 x4, 0.0025 x2, 1e-10 x4, 0.5 x2), P0 = diag(1e-4 x4, 1e-2 x6, 0.5 x2) both.
#
# Deliberate departure from Table 4.6 (measured, see config/scenarios/README.md "Findings"): the
# T_e random walk's Q = 0.5 adds only Q Ts^2 = 5e-7 N^2 m^2 per step through Gamma Q Gamma^T
# (~0.02 N m of drift per second) while the operator's torque rises by 2 N m within 1.6 s, so
# theta (Q = 0.0025) and the friction states absorb it: with Table 4.6's Q the master's theta
# leaves the truth it starts from by 77 %, its vv goes to -0.67 (truth 0.065) and its force RMSE
# is 0.81 / 0.39 N m. Here Q of the T_e states is 100 on both sides and theta/friction get
# 1e-10 (held at their start: exact on the master, 20 % off on the slave).
# - master P0 on theta, vv, vc = 1e-10 (Table: 1e-2): the master starts at the truth and the thesis
#   reports its estimates "do not change and remain the same throughout the simulation"; with
#   P0 = 1e-2 they do move here (K = 200: theta1 -48 % by 20 s; K = 0.9: theta (1.27, 1.44)), and
#   under K = 200 they act as an adaptive gain that quenches the sampled-data oscillation below.
# - controller.velocity_delay_steps = 1: the damping -K qd_hat (and the friction compensation)
#   reads the observer's velocity estimate of the previous sample, the one-sample computational
#   delay of a discrete controller (torque k from the observer output of sample k - 1). This is
#   the mechanism of the thesis' high-gain divergence (config/scenarios/README.md "Findings"):
#   qd_k+1 = qd_k - a qd_k-1 with a = K dt / lambda_min(M) = 200 * 1e-3 / 0.185 = 1.08 grows by
#   sqrt(a) = 1.040 per sample (e-folding 25 ms: noise level to ~1 rad in ~0.25 s); without the
#   delay (DESIGN's causal order) the linearized loop plant + EKF gain + law has spectral radius
#   1.000 for K = 0.9, 2.2 and 200, with it 1.000, 1.000 and 1.040. For K = 0.9 / 2.2 it is
#   harmless (a = 0.005 / 0.012).
#
# Control law: controller.variant = pd (eaob_teleop.control.delayed_force_position, default):
# the delayed P+d of [162] with the IEAOB's estimated gravity and friction compensation. The law
# as printed ((4.27a) with -T_h_hat and the ||T_h - T_e||^2 brake) keeps the master still under
# a force-source operator (see that module's docstring and the control tests), so the slave
# would never reach the wall; `--set controller.variant=printed` runs it.
#
# Values the thesis leaves unstated, chosen here:
# - delay distribution: uniform in [0.05, 0.35] s, one draw held for 0.1 s (channel delay
#   hold_s = 0.1), FIFO delivery, independent streams forward and backward. With a fresh draw
#   per 1 kHz packet, FIFO delivery pins the age of the newest packet near the upper bound
#   (~0.34 s, almost constant); holding a draw for 0.1 s gives the step-wise time-varying delay
#   across the whole range that the thesis' delay plots show.
# - master measurement noise: Gaussian, variance 1e-7 rad^2 (= the master's R); no quantization;
#   the slave encoder is exact (the thesis puts the disturbance on the slave as 20 % parameter
#   variation). Seed 0.
# - duration 20 s; RK4 with 2 substeps per period, torque held (ZOH); no torque limit.
description: "4.5.4.1 (simulated): planar 2-DOF pair, delay law (P+d reading), uniform delays [0.05, 0.35] s, IEAOB-1 both sides"
type: bilateral
model: planar_2dof
dt: 0.001
duration_s: 20.0
seed: 0
plant:
  substeps: 2
  master: {theta: [1.0, 2.0], vv: [0.065, 0.065], vc: [0.013, 0.013], q0: [0.0, 0.0]}
  slave: {theta: [1.0, 2.0], vv: [0.065, 0.065], vc: [0.013, 0.013], q0: [0.0, 0.0]}
sensor:
  master: {resolution: null, noise_var: 1.0e-7}
  slave: {resolution: null, noise_var: 0.0}
operator: {type: rectified_sine, amplitude: [1.0, 0.5]}
environment:
  - {type: spring_wall, stiffness: [20.0, 20.0], position: [0.3, 0.3]}
controller:
  type: delayed_force_position
  variant: pd
  velocity_delay_steps: 1
  Km: [0.9, 0.9]
  Pm: [1.4, 0.9]
  Ks: [0.9, 0.9]
  Ps: [1.4, 0.9]
channel:
  forward: {delay: {type: uniform, min: 0.05, max: 0.35, hold_s: 0.1}}
  backward: {delay: {type: uniform, min: 0.05, max: 0.35, hold_s: 0.1}}
estimators:
  master:
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 0.065, 0.065, 0.013, 0.013, 0.0, 0.0]
    R: [1.0e-7, 1.0e-7]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 100.0, 100.0]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.5, 0.5]
  slave:
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 0.0, 0.0, 1.2, 2.4, 0.078, 0.078, 0.0156, 0.0156, 0.0, 0.0]
    R: [1.0e-4, 1.0e-4]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 100.0, 100.0]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 0.5, 0.5]
runner:
  divergence_bound: 50.0
