# thesis_5_4_3_nicosia: thesis 5.4.3, the comparison of Table 5.8 (Nicosia observer based
# delayed teleoperation), SIMULATED: everything as thesis_5_4_3.yaml (plants, truth, encoders,
# impedance hand, block, delay law (4.27) P+d reading with Km = Ks = 0.8, Pm = Ps = 2.0, delays
# uniform [0.04, 0.2] s held 0.02 s, seed 0, 12 s), except the observers: Nicosia (3.35)-(3.36)
# with K1 = diag(5, 5), K2 = diag(10, 10) on both sides (thesis_scenarios.yaml `nicosia`).
# Published (Table 5.8): Nicosia E_q = (2.3, 3.1, 2.8) mm, E_T = 4.5e-2, 3.7e-2 N m against the
# IEAOB's (1.6, 1.2, 1.4) mm, 2.3e-4, 3.0e-4 N m.
#
# Values the thesis leaves unstated, chosen here:
# - the Nicosia observers' model (fixed, no adaptation): the IEAOB's initial values of
#   thesis_5_4_3 (master theta = theta_r = truth, friction vv = (1.5e-3, -0.5e-3), vc = (2.7e-3,
#   -1.3e-3); slave theta about -22 % off, vv = (-5.2e-3, 2.0e-3), vc = (1.6e-3, 0.1e-3); the
#   x0 friction entries read (vv1, vv3, vc1, vc3) as in thesis_5_4_3), so the two files differ
#   only in the observer. The law uses the Nicosia estimate's q, qd, T_ext and (fixed) theta,
#   friction for its gravity/friction compensation.
description: "5.4.3 comparison (simulated): thesis_5_4_3 with Nicosia observers (K1 = 5, K2 = 10) on both sides"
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
  type: delayed_force_position
  variant: pd
  Km: [0.8, 0.8]
  Pm: [2.0, 2.0]
  Ks: [0.8, 0.8]
  Ps: [2.0, 2.0]
channel:
  forward: {delay: {type: uniform, min: 0.04, max: 0.2, hold_s: 0.02}}
  backward: {delay: {type: uniform, min: 0.04, max: 0.2, hold_s: 0.02}}
estimators:
  master:
    kind: nicosia
    K1: [5.0, 5.0]
    K2: [10.0, 10.0]
    theta: [5.0e-3, -2.2e-3, -3.2e-3, 3.5e-3, 2.2e-3, 2.1e-3, 1.6e-1, -5.5e-3]
    vv: [1.5e-3, -0.5e-3]
    vc: [2.7e-3, -1.3e-3]
  slave:
    kind: nicosia
    K1: [5.0, 5.0]
    K2: [10.0, 10.0]
    theta: [3.9e-3, -1.7e-3, -2.5e-3, 2.7e-3, 1.7e-3, 1.6e-3, 1.25e-1, -4.3e-3]
    vv: [-5.2e-3, 2.0e-3]
    vc: [1.6e-3, 0.1e-3]
runner:
  divergence_bound: 3.2
