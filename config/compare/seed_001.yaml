# Seed 001's own systems (seed_001_passivity_pd's pair, hand, block and channel: the Phantom
# joints 1+3 pair standing in for the Delta robots, one-way delays uniform 1-3 ms held 20 ms,
# round trip <= tau_rt = 6 ms), with seed 001's KFSO + DOB and with thesis 5.4.3's IEAOB-1, for
# seed 001's two laws (each its scenario file's gains: seed_001_passivity_pd, _acceleration) and
# the thesis' P+d, TDPA and wave variables with thesis_5_4_3_delays' gains.
# eaob-compare config/compare/seed_001.yaml
description: "seed 001 systems (tau_rt = 6 ms): KFSO + DOB vs IEAOB-1, seed 001's laws beside the others"
base: ../scenarios/seed_001_passivity_pd.yaml
seed: 0
observers:
  kfso: []
  ieaob1:
    master: {P0: [1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 0.0001, 0.0001], Q: [1.0e-07, 1.0e-07, 0.0001, 0.0001, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1000.0, 1000.0], R: [0.0001, 0.0001], kind: ieaob, order: 1, x0: [0.0, 0.0, 0.0, 0.0, 0.005, -0.0022, -0.0032, 0.0035, 0.0022, 0.0021, 0.16, -0.0055, 0.0015, -0.0005, 0.0027, -0.0013, 0.0, 0.0]}
    slave: {P0: [1.0e-06, 1.0e-06, 1.0e-06, 1.0e-06, 9.5e-07, 1.8e-07, 3.9e-07, 4.6e-07, 1.8e-07, 1.6e-07, 0.00098, 1.2e-06, 4.0e-06, 4.0e-06, 4.0e-06, 4.0e-06, 0.0001, 0.0001], Q: [1.0e-07, 1.0e-07, 0.0001, 0.0001, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1.0e-07, 1000.0, 1000.0], R: [0.0001, 0.0001], kind: ieaob, order: 1, x0: [0.0, 0.0, 0.0, 0.0, 0.0039, -0.0017, -0.0025, 0.0027, 0.0017, 0.0016, 0.125, -0.0043, -0.0052, 0.002, 0.0016, 0.0001, 0.0, 0.0]}
laws:
  passivity_pd_7_8: null
  acceleration: {type: acceleration_bilateral, Kp: [100.0, 100.0], Kv: [20.0, 20.0], Kf: [200.0, 200.0], D: [10.0, 10.0]}
  pd_4_27: {type: delayed_force_position, variant: pd, Km: [0.8, 0.8], Pm: [2.0, 2.0], Ks: [0.8, 0.8], Ps: [2.0, 2.0]}
  tdpa: {type: tdpa, variant: pd, K: [0.8, 0.8], P: [2.0, 2.0]}
  wave: {type: wave_variables, b: [0.5, 0.5], Kv: [0.5, 0.5], Kp: [2.0, 2.0], wave_cutoff: 60.0}
