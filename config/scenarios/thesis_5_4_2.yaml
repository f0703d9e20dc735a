# thesis_5_4_2: thesis 5.4.2 "IEAOB based four channel bilateral teleoperation without delay:
# IEAOB VS RTOB", Table 5.5, Figures 5.18-5.19, Table 5.6, here SIMULATED (the thesis ran a pair
# of Phantom Omni devices): joint 1 of each device only (joints 2, 3 locked), modelled as a
# rotary joint without gravity (rotary_1dof, (4.20)) with Table 5.5's truth M = 5.0e-3 kg m^2,
# vv = -1.5e-3, vc = 1.0e-3; four-channel law (4.21)-(4.23) with Kp = 0.9, Kv = 0.6, Kf = 0.5 on
# both sides; Ts = 1 ms; an aluminium block at about 0.42 rad on the slave. IEAOB-1 on both
# sides, state [q, qd, M, vv, vc, Te]: master x0 = (0, 0, 5.0e-3, -1.5e-3, 1.0e-3, 0) (truth),
# slave x0 = (0, 0, 1.0e-2, -3e-3, 2.0e-3, 0) ("50 % variation"); R = 1e-4; Q = diag(1e-7 x5,
# 1e-6); P0 = diag(1e-6 x5, 1e-4). Published (Table 5.6): E_q = 1.1e-4, E_T = 2.3e-4 N m
# (RTOB: 1.5e-4, 0.64), contacts around (0.8, 2.8), (4.0, 6.9), (8.2, 11.2) s of a 14 s run.
#
# Law reading: gains = torque. Table 5.5's gains on M = 5e-3 read at acceleration level would
# give a coupling of 4.5e-3 N m/rad; read as torque gains (N m/rad, N m s/rad, N m/N m) the
# differential mode has w0 = sqrt(2 Kp / M) = 19 rad/s. Torque T_c = a + T_f_hat + te_hat.
#
# Deliberate departures (measured, see config/scenarios/README.md "Findings"):
# - controller.D = 0.1 N m s/rad (viscous anchoring, seed 001; not in (4.23)): in contact the
#   common mode M x_c'' = -2 Kf k_e x_c / 2 (k_e = 20 N m/rad: 45 rad/s) is undamped, as in
#   thesis_4_4_3; D = 0.1 damps it (zeta ~ 0.2; 0.3 gave zeta 0.7 but slowed free motion so much that
#   the slave reached the block for 0.3 s per push only; 0.05 gave 1.8x the torque RMS).
# - Q on qd = 1e-4 and on T_e = 1000 (as thesis_5_4_3): Table 5.5's 1e-7 / 1e-6 add
#   Q Ts^2 = 1e-12 N^2 m^2 per step to T_e and cannot follow a hand or the block.
#
# Values the thesis leaves unstated, chosen here:
# - the block: a one-sided linear wall at 0.42 rad, 20 N m/rad (1000 N/m at the Phantom's
#   ~0.14 m radius) and 0.05 N m s/rad.
# - operator: an impedance hand in joint space, K_h = 0.5 N m/rad, B_h = 0.01 N m s/rad,
#   pulling toward q_int = 0.3 - 0.3 cos(2 pi t / 3.7): three pushes into the block in 14 s.
# - encoders: quantization 4.12e-4 rad plus N(0, 1e-8) on both devices (as thesis_5_4_3);
#   seed 0; 14 s; RK4 with 2 substeps, ZOH torque; no channel delay (5.4.2 is "without delay").
description: "5.4.2 (simulated): Phantom joint 1 pair, IEAOB four-channel (4.21)-(4.23), block at 0.42 rad"
type: bilateral
model: rotary_1dof
dt: 0.001
duration_s: 14.0
seed: 0
plant:
  substeps: 2
  master: {theta: [5.0e-3], vv: [-1.5e-3], vc: [1.0e-3], q0: [0.0]}
  slave: {theta: [5.0e-3], vv: [-1.5e-3], vc: [1.0e-3], q0: [0.0]}
sensor:
  master: {resolution: 4.12e-4, noise_var: 1.0e-8}
  slave: {resolution: 4.12e-4, noise_var: 1.0e-8}
operator:
  type: impedance_hand
  stiffness: [0.5]
  damping: [0.01]
  intended:
    - {offset: 0.3, sines: [{amp: -0.3, freq: 1.6981582, phase_pi: 0.5}]}
environment:
  - {type: spring_wall, stiffness: 20.0, position: 0.42, damping: 0.05}
controller: {type: four_channel, gains: torque, Kp: 0.9, Kv: 0.6, Kf: 0.5, D: 0.1}
channel: null
estimators:
  master:
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 5.0e-3, -1.5e-3, 1.0e-3, 0.0]
    R: [1.0e-4]
    Q: [1.0e-7, 1.0e-4, 1.0e-7, 1.0e-7, 1.0e-7, 1000.0]
    P0: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-4]
  slave:
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 1.0e-2, -3.0e-3, 2.0e-3, 0.0]
    R: [1.0e-4]
    Q: [1.0e-7, 1.0e-4, 1.0e-7, 1.0e-7, 1.0e-7, 1000.0]
    P0: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-4]
runner:
  divergence_bound: 3.2
