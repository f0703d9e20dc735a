# seed_001_passivity_pd: seed 001 chapter 7, "PD control scheme with gravity compensation and
# passivity terms", SIMULATED: delayed PD + passivity dissipation (7.6) with Kdiss by (7.8) from
# the round-trip bound tau_rt = 6 ms (the seed's value), which meets (7.7) with equality, the
# cascade PD of 6.2 (outer P position loop with velocity feed-forward, inner velocity loop, then
# M(q_hat) a + g(q_hat)) and the FIR pre-filter (7.9), k = 0.9, on the received target; a
# Kalman-filter state observer per joint (KFSO, (8.1)-(8.8)) with its disturbance observer on
# each side (seed 001 chapter 8 pairs them: "Kalman filters ... and a disturbance observer").
#
# The pair: the seed ran two EEDURO Delta robots (3-DOF parallel, Cartesian space, fk and the
# Jacobian around the law); no Delta model exists here. The Phantom Omni pair on joints 1 and 3
# (phantom_omni_2dof, thesis 5.4.3's devices and truth) stands in: a desktop device of the
# Deltas' size and workspace with geared DC motors and encoders only, the pair whose node graph
# is proven lockstep-equal to the runner. The law runs in joint space (per joint = per motor,
# as the seed's KFSO); with joint 2 locked the 2-DOF Phantom's inertia is diagonal, so the
# KFSO's per-motor model is exact and its DOB term (M - diag M) qdd is identically zero.
#
# Channel: one-way delays uniform in [1, 3] ms, held 20 ms, FIFO, both ways, so the round trip
# never exceeds tau_rt = 6 ms (the seed's LAN; every delay >= dt, as the lockstep graph needs).
# Start-up handshake (seed 001 6.3: neither side uses the other's data before both are
# initialized): each law outputs its safe torque g(q_hat) - B qd_hat until the first packet
# arrives and engages without a torque step (eaob_teleop.control BilateralLaw.torque); in the node
# graph a controller neither sends nor uses packets before its device reports ready.
#
# Gains (not given in the seed's text): the cascade from bandwidth (6.2), w0 = 10 rad/s, D = 0.7:
# Kp = w0^2 = 100 1/s^2, Kd = 2 D w0 = 14 1/s (K~v = 14, K~p = w0 / (2 D) = 7.1); Kdiss = tau_rt /
# 2 Kp = 0.3 1/s (7.8); P = 0 (the seed). (7.7) is checked at construction against t1max + t2max
# = 6 ms (no warning). Operator, block, truth and encoders: thesis_5_4_3's (impedance hand, four
# pushes into the aluminium block in 12 s).
# KFSO per joint: Q = (1e-12, 1e-6, 1e-5) per step on (q, qd, tau_ext), R = 2.4e-8 rad^2
# (quantization 4.12e-4^2 / 12 + noise 1e-8), P0 = (1e-8, 1e-6, 1e-4), DOB cut-off 50 rad/s,
# the model's nominal theta (the truth here), no friction assumed: the KFSO's lumped torque holds
# the friction too (the controller then compensates none).
description: "seed 001 ch. 7 (simulated): PD + passivity (7.6)-(7.9), cascade PD, tau_rt = 6 ms, KFSO + DOB both sides, Phantom 1+3 pair"
type: bilateral
model: phantom_omni_2dof
dt: 0.001
duration_s: 12.0
seed: 0
plant:
  substeps: 2
  master: {theta: [5.0e-3, -2.2e-3, -3.2e-3, 3.5e-3, 2.2e-3, 2.1e-3, 1.6e-1, -5.5e-3], vv: [-1.55e-3, -0.7e-3], vc: [1.0e-3, 1.0e-3]}
  slave: {theta: [5.0e-3, -2.2e-3, -3.2e-3, 3.5e-3, 2.2e-3, 2.1e-3, 1.6e-1, -5.5e-3], vv: [-1.55e-3, -0.7e-3], vc: [1.0e-3, 1.0e-3]}
sensor:
  master: {resolution: 4.12e-4, noise_var: 1.0e-8}
  slave: {resolution: 4.12e-4, noise_var: 1.0e-8}
operator:
  type: impedance_hand
  stiffness: [1.0, 1.0]
  damping: [0.03, 0.03]
  intended:
    - {offset: 0.35, sines: [{amp: -0.35, freq: 2.0943951, phase_pi: 0.5}]}
    - {offset: 0.3, sines: [{amp: -0.3, freq: 2.0943951, phase_pi: 0.5}]}
environment:
  - {type: task_space_wall, normal: [-1.0, 0.0, 0.0], point: [-0.048, -0.011, 0.015], stiffness: 1000.0, damping: 1.0}
controller:
  type: passivity_pd
  form: cascade
  Kp: [100.0, 100.0]
  Kd: [14.0, 14.0]
  tau_rt: 0.006
  prefilter: true
  prefilter_k: 0.9
channel:
  forward: {delay: {type: uniform, min: 0.001, max: 0.003, hold_s: 0.02}}
  backward: {delay: {type: uniform, min: 0.001, max: 0.003, hold_s: 0.02}}
estimators:
  master: {kind: kfso, Q: [1.0e-12, 1.0e-6, 1.0e-5], R: [2.4e-8, 2.4e-8], P0: [1.0e-8, 1.0e-6, 1.0e-4], dob_cutoff: 50.0}
  slave: {kind: kfso, Q: [1.0e-12, 1.0e-6, 1.0e-5], R: [2.4e-8, 2.4e-8], P0: [1.0e-8, 1.0e-6, 1.0e-4], dob_cutoff: 50.0}
runner:
  divergence_bound: 3.2
