# thesis_3_7_sim1_lownoise: a variant of thesis 3.7.2.5.1 (2) (Table 3.1) with the 10% parameter
# variation but LOW measurement noise, to test identifiability of theta and friction and the
# contact-aware T_e process noise that 3.8.2.1 suggests ("a low value of Q is chosen when the
# system is almost perfectly tuned and increase it momentarily when an object is contacted").
# Not a thesis figure: an extension. Plant, controller (3.39), desired trajectory and walls as
# thesis_3_7_sim1 (Te1 = 5 (q1 - 0.3), Te2 = 10 (q2 - 0.3), one-sided).
#
# Values chosen here (none are in the thesis):
# - observers' assumed model 1.1 x truth (Table 3.1 disturbed x0: theta 1.1, 2.2; vv 0.071; vc 0.014).
# - encoder noise: Gaussian, variance 1e-8 rad^2 per joint (std 1e-4 rad), no quantization;
#   IEAOB R = diag(1e-8, 1e-8) to match; seed 0; duration 20 s.
# - two IEAOB-1 in their OWN closed loops (each feeds the controller), same noise realization:
#     ieaob1        : contact-aware Q ON (eaob_teleop.estimation.contact), one decision for the
#                     arm: T_e process noise q_te_free = 1e-6 in free motion (so theta and
#                     friction, not T_e, explain the free-motion dynamics) and q_te_contact = 50
#                     in contact (Table 3.1's 0.5 gives a T_e random walk of ~0.7 N m/s through
#                     Gamma Q Gamma^T = Q Ts^2, too slow for the 5-10 N m/rad walls: the NIS
#                     stays at 20-70 in contact); theta/friction Q scaled by 0 and their
#                     correction frozen while in contact (freeze_params, a Schmidt update); a
#                     contact is raised when the smoothed per-joint normalized innovation
#                     exceeds 4 (its free-motion mean is 1; tau 0.02 s), confirmed once
#                     |T_e_hat| > 0.05 N m (dropped after 0.3 s if never confirmed), released
#                     0.05 s after every |T_e_hat| fell below 0.05 N m.
#                     Chosen by a small sweep (q_te_free 1e-8..1e-4, threshold 4/6/9; README):
#                     threshold 4 identified Coulomb friction best; tune with
#                     --set estimators.ieaob1.contact.KEY=VALUE.
#     ieaob1_fixedq : the same observer with contact-aware Q OFF (Table 3.1's fixed Q, 0.5 on T_e).
#   Otherwise both use Table 3.1's Q and P0.
# - RK4 with 2 substeps per period, T_c held (ZOH); plant starts at rest at q = 0.
description: "3.7 sim 1 variant: 10% variation, low noise (1e-8); IEAOB-1 with contact-aware Q vs fixed Q"
type: single_arm
model: planar_2dof
dt: 0.001
duration_s: 20.0
seed: 0
plant:
  theta: [1.0, 2.0]
  vv: [0.065, 0.065]
  vc: [0.013, 0.013]
  q0: [0.0, 0.0]
  qd0: [0.0, 0.0]
  substeps: 2
sensor:
  resolution: null
  noise_var: 1.0e-8
desired:
  - {offset: 0.0, sines: [{amp: 0.5, freq: 1.0}]}
  - {offset: 0.0, sines: [{amp: 0.7, freq: 1.0}]}
controller:
  law: computed_torque
  Kp: [49.0, 49.0]
  Kd: [14.0, 14.0]
  tau_max: null
environment:
  - {type: spring_wall, stiffness: [5.0, 10.0], position: [0.3, 0.3], damping: 0.0, direction: 1}
estimators:
  ieaob1:
    kind: ieaob
    order: 1
    #   [q1,  q2,  qd1, qd2, th1, th2, vv1,   vv2,   vc1,   vc2,   Te1, Te2]
    x0: [0.0, 0.0, 0.0, 0.0, 1.1, 2.2, 0.071, 0.071, 0.014, 0.014, 0.0, 0.0]
    R: [1.0e-8, 1.0e-8]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.0025, 0.0025, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.5, 0.5]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 0.5, 0.5]
    contact:
      q_te_free: [1.0e-6, 1.0e-6]
      q_te_contact: [50.0, 50.0]
      param_q_scale_contact: 0.0
      nis_threshold: 4.0
      nis_tau_s: 0.02
      te_threshold: [0.05, 0.05]
      hold_s: 0.05
      min_contact_s: 0.05
      confirm_timeout_s: 0.3
      freeze_params: true
  ieaob1_fixedq:
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 0.0, 0.0, 1.1, 2.2, 0.071, 0.071, 0.014, 0.014, 0.0, 0.0]
    R: [1.0e-8, 1.0e-8]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.0025, 0.0025, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.5, 0.5]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 0.5, 0.5]
runner:
  divergence_bound: 50.0
  merge_gap_s: 0.0
