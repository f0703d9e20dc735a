# A stiff wall: thesis 4.5.4.1's planar 2-DOF pair (IEAOB-1 both sides, the rectified-sine force
# operator, delays uniform 50-350 ms held 0.1 s, velocity estimate one sample old) with its spring
# walls at 10x their stiffness (200 N m/rad on both joints instead of 20), 20 s, with the
# file's IEAOB-1 and with seed 001's KFSO + DOB. Gains: the file's P+d ones (K 0.9, P 1.4 / 0.9)
# for the P+d laws and TDPA; wave b = 2 with the slave servo matched (Kv = b) and Kp = 5;
# PD + passivity direct (7.6) with Kp = P, Kd = 0.5 and Kdiss by (7.8) from the channel's bound
# (tau = 0.7 s: Kdiss = 0.49 / 0.32); acceleration law Kp 25, Kv 10, Kf 1, D 2 (1/s^2, 1/s).
# tdpa_no_tf: TDPA without the estimated friction compensation, which is outside the observed
# two-port (with the IEAOB's slave friction estimate it is where tdpa's energy comes from).
# eaob-compare config/compare/stiff_wall.yaml
description: "thesis 4.5.4.1 pair, walls at 10x stiffness (200 N m/rad), delays 50-350 ms"
base: ../scenarios/thesis_4_5_4_small_delay.yaml
set: ["environment.0.stiffness=[200.0, 200.0]"]
seed: 0
observers:
  ieaob1: []             # the file's IEAOB-1 on both sides
  kfso:                  # seed 001's per-joint KFSO + DOB (8.1)-(8.8), the true friction assumed
    master: {kind: kfso, Q: [1.0e-12, 1.0e-10, 1.0], R: [1.0e-7, 1.0e-7], P0: [1.0e-4, 1.0e-4, 1.0], dob_cutoff: 100.0, vv: [0.065, 0.065], vc: [0.013, 0.013]}
    slave: {kind: kfso, Q: [1.0e-12, 1.0e-10, 1.0], R: [1.0e-7, 1.0e-7], P0: [1.0e-4, 1.0e-4, 1.0], dob_cutoff: 100.0, vv: [0.065, 0.065], vc: [0.013, 0.013]}
laws:
  pd_4_27: {type: delayed_force_position, variant: pd, velocity_delay_steps: 1, Km: [0.9, 0.9], Pm: [1.4, 0.9], Ks: [0.9, 0.9], Ps: [1.4, 0.9]}
  pd_reflection: {type: delayed_force_position, variant: pd_reflection, velocity_delay_steps: 1, Km: [0.9, 0.9], Pm: [1.4, 0.9], Ks: [0.9, 0.9], Ps: [1.4, 0.9]}
  tdpa: {type: tdpa, variant: pd, K: [0.9, 0.9], P: [1.4, 0.9]}
  tdpa_reflection: {type: tdpa, variant: pd_reflection, K: [0.9, 0.9], P: [1.4, 0.9]}
  tdpa_no_tf: {type: tdpa, variant: pd, K: [0.9, 0.9], P: [1.4, 0.9], compensate_friction: false}
  wave: {type: wave_variables, b: [2.0, 2.0], Kp: [5.0, 5.0], wave_cutoff: 30.0}
  passivity_pd_7_8: {type: passivity_pd, form: direct, Kp: [1.4, 0.9], Kd: [0.5, 0.5]}
  acceleration: {type: acceleration_bilateral, Kp: [25.0, 25.0], Kv: [10.0, 10.0], Kf: [1.0, 1.0], D: [2.0, 2.0]}
