# The thesis 5.4.3 pair (Phantom joints 1+3, IEAOB-1 both sides, the impedance hand's four pushes
# into the aluminium block, 12 s) under the thesis' channel (uniform 40-200 ms each way, a draw
# held 20 ms) and under a harsher one (normal delay, mean 0.3 s, std 0.1 s, clipped at 1 ms, held
# 20 ms; Gilbert-Elliott loss, p_gb = 1/30, p_bg = 0.3: 10 % of the packets in bursts of 3.3 on
# average), for the thesis' law and the comparison laws with the same gains where they share them.
# eaob-compare config/compare/thesis_5_4_3_delays.yaml
description: "thesis 5.4.3 pair: thesis channel vs normal(0.3, 0.1) s + Gilbert-Elliott 10 % loss"
base: ../scenarios/thesis_5_4_3.yaml
seed: 0
observers: {ieaob1: []}
laws:
  pd_4_27: {type: delayed_force_position, variant: pd, Km: [0.8, 0.8], Pm: [2.0, 2.0], Ks: [0.8, 0.8], Ps: [2.0, 2.0]}
  tdpa: {type: tdpa, variant: pd, K: [0.8, 0.8], P: [2.0, 2.0]}
  wave: {type: wave_variables, b: [0.5, 0.5], Kv: [0.5, 0.5], Kp: [2.0, 2.0], wave_cutoff: 60.0}
  passivity_pd_7_8: {type: passivity_pd, form: cascade, Kp: [100.0, 100.0], Kd: [14.0, 14.0]}
  acceleration: {type: acceleration_bilateral, Kp: [100.0, 100.0], Kv: [20.0, 20.0], Kf: [200.0, 200.0], D: [10.0, 10.0]}
channels:
  thesis:
    forward: {delay: {type: uniform, min: 0.04, max: 0.2, hold_s: 0.02}}
    backward: {delay: {type: uniform, min: 0.04, max: 0.2, hold_s: 0.02}}
  harsh:
    forward:
      delay: {type: normal, mean: 0.3, jitter_std: 0.1, min: 0.001, truncate: clip, hold_s: 0.02}
      loss: {type: gilbert_elliott, p_gb: 0.0333333, p_bg: 0.3}
    backward:
      delay: {type: normal, mean: 0.3, jitter_std: 0.1, min: 0.001, truncate: clip, hold_s: 0.02}
      loss: {type: gilbert_elliott, p_gb: 0.0333333, p_bg: 0.3}
