# sample_session: the committed sample bag's scenario (bags/sample/, scripts/record_sample.sh):
# a COPY of thesis_5_4_3 (the config has no include / base mechanism) with two changes, so that
# a short session holds free motion AND contact on the slave:
# - duration_s 3.0 instead of 12 (a 3 s lockstep recording is ~4 MB; 12 s is ~15 MB);
# - the aluminium block's plane moved from x = -0.048 to x = -0.038 m (point
#   (-0.038, -0.011, 0.015)): in thesis_5_4_3 the first contact starts at 4.63 s; here the slave
#   touches the block at 2.062 s and leaves it at 2.801 s (offline runner, seed 0; free motion
#   0-2.06 s and 2.80-3.0 s).
# Everything else (models, truth, observers, gains, delays, seed) is thesis_5_4_3 verbatim; when
# thesis_5_4_3 changes, change this copy with it. thesis_5_4_3's header follows.
#
# (thesis_5_4_3:) thesis 5.4.3 "IEAOB based delayed bilateral teleoperation", Table 5.7, Figures
# 5.21-5.27, Table 5.8, here SIMULATED (the thesis ran a pair of Phantom Omni devices): the
# Phantom on joints 1 and 3 (phantom_omni_2dof (5.13), joint 2 locked), delay law (4.27) with
# Km = Ks = diag(0.8, 0.8), Pm = Ps = diag(2.0, 2.0); forward and backward delays uniform in
# [0.04, 0.2] s; Ts = 1 ms; aluminium block at (-4.8, -1.1, 1.5) cm on the slave. IEAOB-1 on
# both sides, state [q1, q3, qd1, qd3, theta(8), vv1, vv3, vc1, vc3, Te1, Te3]:
#   master x0 theta = theta_r of [165] (5.0e-3, -2.2e-3, -3.2e-3, 3.5e-3, 2.2e-3, 2.1e-3, 1.6e-1,
#   -5.5e-3), friction (1.5e-3, -0.5e-3, 2.7e-3, -1.3e-3); slave x0 theta = (3.9e-3, -1.7e-3,
#   -2.5e-3, 2.7e-3, 1.7e-3, 1.6e-3, 1.25e-1, -4.3e-3) (about -22 %), friction (-5.2e-3, 2.0e-3,
#   1.6e-3, 0.1e-3); R = 1e-4 I; Q = 1e-7 on the 16 q/qd/theta/friction states; P0 = 1e-6 there
#   and 1e-4 on T_e. Published (Table 5.8): E_q = (1.6, 1.2, 1.4) mm free motion; E_T = 2.3e-4,
#   3.0e-4 N m in contact (Nicosia: 4.5e-2, 3.7e-2).
#
# Deliberate departures (measured, see README "Findings"):
# - the T_e random walk's Q = 1e-6 adds 1e-12 N^2 m^2 per step (Gamma Q Gamma^T = Q Ts^2) and
#   cannot follow a hand or a block: Q = 1000 on the T_e states of both sides.
# - Q = 1e-4 on qd (as thesis_5_3): with Table 5.7's 1e-7 the velocity estimate lags and the
#   slave's joint 3 (M33 = 2.1e-3) runs away within 1.4-2.2 s (|q3| > 3.2 rad).
# - the slave's P0 of theta and friction relative to the magnitudes (as thesis_5_3): (0.25
#   theta_0)^2 and (2e-3)^2; with 1e-6 (a prior std of 50-100 % of the theta entries ~1e-3)
#   theta_hat drifted 84 % away and the slave diverged.
#
# Values the thesis leaves unstated, chosen here:
# - truth: theta = theta_r on both devices; friction vv = (-1.55e-3, -0.7e-3), vc = (1.0e-3,
#   1.0e-3) on both (the values the slave's friction converged to in the text); friction x0
#   entries read in the order (vv1, vv3, vc1, vc3).
# - operator: an impedance hand in joint space (a person reacts to force feedback), K_h = 1
#   N m/rad, B_h = 0.03 N m s/rad, pulling toward q1_int = 0.35 - 0.35 cos(2 pi t / 3),
#   q3_int = 0.3 - 0.3 cos(2 pi t / 3): four pushes into the block in 12 s, as the thesis made.
# - the block: a plane x = -0.048 m through (-4.8, -1.1, 1.5) cm, the wall filling x < -0.048
#   (normal (-1, 0, 0)), linear, 1000 N/m and 1 N s/m (aluminium behind a Phantom's compliance).
# - delays: uniform [0.04, 0.2] s, one draw held for 0.02 s (hold_s), FIFO delivery: per-packet
#   draws at 1 kHz with FIFO would pin the newest packet's age near 0.2 s.
# - encoders: quantization 4.12e-4 rad plus N(0, 1e-8) on both devices; seed 0; 12 s (the
#   thesis' run); RK4 with 2 substeps, ZOH torque; divergence bound 3.2 rad.
description: "sample bag session: thesis_5_4_3 shortened to 3 s, block at x = -0.038 m (contact 2.06-2.80 s)"
type: bilateral
model: phantom_omni_2dof
dt: 0.001
duration_s: 3.0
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
  - {type: task_space_wall, normal: [-1.0, 0.0, 0.0], point: [-0.038, -0.011, 0.015], stiffness: 1000.0, damping: 1.0}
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
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 0.0, 0.0, 5.0e-3, -2.2e-3, -3.2e-3, 3.5e-3, 2.2e-3, 2.1e-3, 1.6e-1, -5.5e-3,
         1.5e-3, -0.5e-3, 2.7e-3, -1.3e-3, 0.0, 0.0]
    R: [1.0e-4, 1.0e-4]
    Q: [1.0e-7, 1.0e-7, 1.0e-4, 1.0e-4, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7,
        1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1000.0, 1000.0]
    P0: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6,
         1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-4, 1.0e-4]
  slave:
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 0.0, 0.0, 3.9e-3, -1.7e-3, -2.5e-3, 2.7e-3, 1.7e-3, 1.6e-3, 1.25e-1, -4.3e-3,
         -5.2e-3, 2.0e-3, 1.6e-3, 0.1e-3, 0.0, 0.0]
    R: [1.0e-4, 1.0e-4]
    Q: [1.0e-7, 1.0e-7, 1.0e-4, 1.0e-4, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7,
        1.0e-7, 1.0e-7, 1.0e-7, 1.0e-7, 1000.0, 1000.0]
    P0: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 9.5e-7, 1.8e-7, 3.9e-7, 4.6e-7, 1.8e-7, 1.6e-7, 9.8e-4, 1.2e-6,
         4.0e-6, 4.0e-6, 4.0e-6, 4.0e-6, 1.0e-4, 1.0e-4]
runner:
  divergence_bound: 3.2
