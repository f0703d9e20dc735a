# thesis_5_4_2_rtob: thesis 5.4.2, the RTOB comparison of Figure 5.20 and Table 5.6, SIMULATED:
# everything as thesis_5_4_2.yaml (plants, truth, encoders, hand, block, four-channel law with
# Kp = 0.9, Kv = 0.6, Kf = 0.5 at torque level and the same anchoring D = 0.1, seed 0, 14 s),
# except the observers: the RTOB of [161]/(3.37) on both sides, cut-off g_r = 100 rad/s
# (Table 5.5), with the model values the IEAOB starts from (master = truth M = 5.0e-3,
# vv = -1.5e-3, vc = 1.0e-3; slave "50 % variation" M = 1.0e-2, vv = -3e-3, vc = 2.0e-3; fixed,
# the RTOB does not adapt). Published (Table 5.6): RTOB E_q = 1.5e-4, E_T = 0.64 N m against the
# IEAOB's 1.1e-4, 2.3e-4.
#
# Reading of Table 5.5's "DOB cutoff frequency 50 rad/s": in [161] a DOB (cut-off g_d) rejects
# the disturbance and an RTOB (g_r) feeds the force servo. Here one observer per side does both:
# the law adds the RTOB's T_e_hat and the assumed friction to the torque (compensate_external,
# the DOB's role), and g_d = 50 rad/s is the RTOB's velocity pseudo-differentiation cut-off
# (velocity_cutoff), the low-pass a DOB puts on its velocity-based estimate. Stated, not measured
# against [161].
description: "5.4.2 comparison (simulated): thesis_5_4_2 with RTOB (cutoff 100 rad/s, DOB/velocity 50 rad/s) on both sides"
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
    kind: rtob
    cutoff: [100.0]
    velocity_cutoff: [50.0]
    theta: [5.0e-3]
    vv: [-1.5e-3]
    vc: [1.0e-3]
  slave:
    kind: rtob
    cutoff: [100.0]
    velocity_cutoff: [50.0]
    theta: [1.0e-2]
    vv: [-3.0e-3]
    vc: [2.0e-3]
runner:
  divergence_bound: 3.2
