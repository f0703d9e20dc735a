# resolved scenario 'sample_session' (defaults filled, overrides applied)
# scenario_overrides of single nodes (their parameter files), not applied here:
#   /phantom_sim: runner.divergence_bound=50.0
description: 'sample bag session: thesis_5_4_3 shortened to 3 s, block at x = -0.038
  m (contact 2.06-2.80 s)'
type: bilateral
model: phantom_omni_2dof
dt: 0.001
duration_s: 3.0
seed: 0
plant:
  substeps: 2
  master:
    theta:
    - 0.005
    - -0.0022
    - -0.0032
    - 0.0035
    - 0.0022
    - 0.0021
    - 0.16
    - -0.0055
    vv:
    - -0.00155
    - -0.0007
    vc:
    - 0.001
    - 0.001
    q0:
    - 0.0
    - 0.0
    qd0:
    - 0.0
    - 0.0
  slave:
    theta:
    - 0.005
    - -0.0022
    - -0.0032
    - 0.0035
    - 0.0022
    - 0.0021
    - 0.16
    - -0.0055
    vv:
    - -0.00155
    - -0.0007
    vc:
    - 0.001
    - 0.001
    q0:
    - 0.0
    - 0.0
    qd0:
    - 0.0
    - 0.0
sensor:
  master:
    resolution:
    - 0.000412
    - 0.000412
    noise_var:
    - 1.0e-08
    - 1.0e-08
  slave:
    resolution:
    - 0.000412
    - 0.000412
    noise_var:
    - 1.0e-08
    - 1.0e-08
operator:
  type: impedance_hand
  stiffness:
  - 1.0
  - 1.0
  damping:
  - 0.03
  - 0.03
  intended:
  - offset: 0.35
    sines:
    - amp: -0.35
      freq: 2.0943951
      phase_pi: 0.5
  - offset: 0.3
    sines:
    - amp: -0.3
      freq: 2.0943951
      phase_pi: 0.5
environment:
- type: task_space_wall
  normal:
  - -1.0
  - 0.0
  - 0.0
  point:
  - -0.038
  - -0.011
  - 0.015
  stiffness: 1000.0
  damping: 1.0
controller:
  type: delayed_force_position
  variant: pd
  Km:
  - 0.8
  - 0.8
  Pm:
  - 2.0
  - 2.0
  Ks:
  - 0.8
  - 0.8
  Ps:
  - 2.0
  - 2.0
channel:
  forward:
    delay:
      type: uniform
      min: 0.04
      max: 0.2
      hold_s: 0.02
  backward:
    delay:
      type: uniform
      min: 0.04
      max: 0.2
      hold_s: 0.02
estimators:
  master:
    kind: ieaob
    order: 1
    x0:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.005
    - -0.0022
    - -0.0032
    - 0.0035
    - 0.0022
    - 0.0021
    - 0.16
    - -0.0055
    - 0.0015
    - -0.0005
    - 0.0027
    - -0.0013
    - 0.0
    - 0.0
    R:
    - 0.0001
    - 0.0001
    Q:
    - 1.0e-07
    - 1.0e-07
    - 0.0001
    - 0.0001
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1000.0
    - 1000.0
    P0:
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 0.0001
    - 0.0001
  slave:
    kind: ieaob
    order: 1
    x0:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0039
    - -0.0017
    - -0.0025
    - 0.0027
    - 0.0017
    - 0.0016
    - 0.125
    - -0.0043
    - -0.0052
    - 0.002
    - 0.0016
    - 0.0001
    - 0.0
    - 0.0
    R:
    - 0.0001
    - 0.0001
    Q:
    - 1.0e-07
    - 1.0e-07
    - 0.0001
    - 0.0001
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1.0e-07
    - 1000.0
    - 1000.0
    P0:
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 1.0e-06
    - 9.5e-07
    - 1.8e-07
    - 3.9e-07
    - 4.6e-07
    - 1.8e-07
    - 1.6e-07
    - 0.00098
    - 1.2e-06
    - 4.0e-06
    - 4.0e-06
    - 4.0e-06
    - 4.0e-06
    - 0.0001
    - 0.0001
runner:
  divergence_bound: 3.2
  merge_gap_s: 0.0
