# thesis_4_4_3: thesis 4.4.3 "Simulation study" of the IEAOB-based four-channel teleoperation
# without delay, (4.20)-(4.23), Table 4.5, Figures 4.22-4.25, SIMULATED. A pair of 1-DOF rotary
# joints (rotary_1dof, (4.20)): truth M = 1.0 kg m^2, vv = 0.08, vc = 0.015 on both devices, at
# rest at q = 0. Operator (force source): T_h = 0.7 sin t. Slave environment: a one-sided stiff
# object T_e = 20 (q_s - 0.3). Four-channel law (4.21)-(4.23) with Kp = 25, Kv = 10, Kf = 12 on
# both sides, Ts = 1 ms, 18 s. IEAOB-1 on both sides, state [q, qd, M, vv, vc, Te] (the table's
# order is our layout as is):
#   master x0 = (0, 0, 1.0, 0.08, 0.015, 0) (= truth), R = 1e-7;
#   slave  x0 = (0, 0, 1.2, 0.096, 0.018, 0) (20 % variation), R = 1e-4;
#   Q = diag(1e-10 x5, 0.5), P0 = diag(1e-4, 1e-2 x4, 0.5) on both sides (Table 4.5).
# Published: contacts (0.51, 3.51), (6.88, 9.85), (13.14, 16.12) s; the slave's M, vv, vc
# converge to the truth (Figs. 4.24-4.25).
#
# Law reading (eaob_teleop.control.four_channel): (4.23) in its action-reaction form (both
# observers' te added, driven to zero), gains at acceleration level (M = 1: the same at torque
# level), torque T_c = M_hat a + T_f_hat + te_hat (DOB-style rejection of "the estimated
# disturbances"), no anchoring damping (D = 0, as (4.23)).
#
# Deliberate departures (measured, see config/scenarios/README.md "Findings"):
# - controller.D = 20 (seed 001's viscous anchoring -D qd on each side's acceleration; not in
#   (4.23)). With D = 0 (the thesis) the run diverges (|q| > 50 rad at 1.8-3.4 s with any T_e
#   noise 0.5 ... 1e4, even with the slave's parameters held at the truth): the common mode of
#   (4.23) is a double integrator of 2 Kf T_h in free motion and an undamped 15.5 rad/s spring
#   (2 Kf k_e = 480 on q_m + q_s) in contact; an ideal loop fed the TRUE states and forces also
#   drifts to |q| > 50 rad by 7.6 s. D = 20 gives the contact mode zeta ~ 0.65.
# - master Q on T_e = 1000 (Table 4.5: 0.5, which adds Q Ts^2 = 5e-7 per step and cannot follow
#   a 0.7 N m/s operator torque: T_h_hat 0.03 N m against 0.33 at 0.5 s).
# - slave: contact-aware T_e noise (eaob_teleop.estimation.contact): Table 4.5's Q = 0.5 on T_e
#   in free motion (so the model error goes to M, vv, vc, as the thesis wants), 1000 in contact,
#   parameters frozen in contact (freeze_params), detected from the innovation (NIS > 4).
#
# Values the thesis leaves unstated, chosen here:
# - encoders: exact on both devices (the thesis names no noise for 4.4.3; its R = 1e-7 / 1e-4
#   are the observers' assumptions); no quantization. Seed 0.
# - the wall: linear spring, no damping, one-sided at 0.3 rad (contact while q_s > 0.3).
# - RK4 with 2 substeps per period, torque held (ZOH); no torque limit.
description: "4.4.3 (simulated): 1-DOF rotary pair, IEAOB four-channel (4.21)-(4.23), Th = 0.7 sin t, wall 20 (qs - 0.3)"
type: bilateral
model: rotary_1dof
dt: 0.001
duration_s: 18.0
seed: 0
plant:
  substeps: 2
  master: {theta: [1.0], vv: [0.08], vc: [0.015], q0: [0.0]}
  slave: {theta: [1.0], vv: [0.08], vc: [0.015], q0: [0.0]}
sensor:
  master: {resolution: null, noise_var: 0.0}
  slave: {resolution: null, noise_var: 0.0}
operator: {type: sine, amplitude: 0.7}
environment:
  - {type: spring_wall, stiffness: 20.0, position: 0.3}
controller: {type: four_channel, Kp: 25.0, Kv: 10.0, Kf: 12.0, D: 20.0}
channel: null
estimators:
  master:
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 1.0, 0.08, 0.015, 0.0]
    R: [1.0e-7]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1000.0]
    P0: [1.0e-4, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 0.5]
  slave:
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 1.2, 0.096, 0.018, 0.0]
    R: [1.0e-4]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.5]
    P0: [1.0e-4, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 0.5]
    contact: {q_te_free: [0.5], q_te_contact: [1000.0], param_q_scale_contact: 0.0, freeze_params: true,
              nis_threshold: 4.0, nis_tau_s: 0.02, te_threshold: [0.05], hold_s: 0.05, min_contact_s: 0.05,
              confirm_timeout_s: 0.3}
runner:
  divergence_bound: 50.0
