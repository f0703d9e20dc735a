# seed_001_acceleration: seed 001 chapter 8, "Bilateral acceleration control scheme with
# disturbance observer and Kalman filters", SIMULATED: force-position bilateral acceleration
# control decomposed into the common mode (force servoing, te_m + te_s -> 0, i.e. T_h = T_e)
# and the differential mode (position regulation, q_m - q_s -> 0), per joint, with the viscous
# anchoring term the seed adds for stability, on KFSO + DOB estimates (8.1)-(8.8) per joint
# (eaob_teleop.control.acceleration_bilateral; the seed's equations end at the KFSO).
#
# The pair and the channel are seed_001_passivity_pd's (the Phantom Omni joints 1+3 pair stands
# in for the seed's Delta robots, see that file; delays uniform [1, 3] ms held 20 ms each way,
# round trip <= 6 ms; the start-up handshake as there). inertia: full = diagonal here (the 2-DOF
# Phantom's M is diagonal), so J a is the seed's per-motor J_m a.
#
# Gains (not given in the seed): differential mode Kp = 100 1/s^2, Kv = 20 1/s; common mode
# Kf = 200 rad/s^2 per N m (about 1 / M of the heavier joint: the free common mode moves like
# the device under half the hand's force); anchoring D = 10 1/s. The delay-margin check of
# acceleration_bilateral (the coupling's margin against (t1max + t2max) / 2 = 3 ms) passes.
# KFSO as seed_001_passivity_pd.
description: "seed 001 ch. 8 (simulated): acceleration-based bilateral control (common-mode force servo, differential-mode position), KFSO + DOB both sides, Phantom 1+3 pair"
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
  type: acceleration_bilateral
  Kp: [100.0, 100.0]
  Kv: [20.0, 20.0]
  Kf: [200.0, 200.0]
  D: [10.0, 10.0]
channel:
  forward: {delay: {type: uniform, min: 0.001, max: 0.003, hold_s: 0.02}}
  backward: {delay: {type: uniform, min: 0.001, max: 0.003, hold_s: 0.02}}
estimators:
  master: {kind: kfso, Q: [1.0e-12, 1.0e-6, 1.0e-5], R: [2.4e-8, 2.4e-8], P0: [1.0e-8, 1.0e-6, 1.0e-4], dob_cutoff: 50.0}
  slave: {kind: kfso, Q: [1.0e-12, 1.0e-6, 1.0e-5], R: [2.4e-8, 2.4e-8], P0: [1.0e-8, 1.0e-6, 1.0e-4], dob_cutoff: 50.0}
runner:
  divergence_bound: 3.2
