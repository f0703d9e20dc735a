# urdf_planar_2dof: thesis_3_7_sim1 (3.7.2.5.1 "Simulation 1", Table 3.1) with the arm given as a
# URDF (`model: urdf`): the example of README "Your own robot".
# The robot: config/urdf/planar_2dof.urdf, the planar 2-DOF arm of (3.28) with l1 = l2 = 1 m and
# tip masses 1.0 / 2.0 kg (theta of (3.29) = [1.0, 2.0]), joints about z, gravity along -z, so
# g = 0 as in the closed form; its M, C, g equal eaob_teleop.models.planar_2dof to 1e-9
# (test/models/test_urdf_planar_config.py). A relative `urdf:` path resolves against this file's
# folder (from any working directory; the resolved scenario.yaml of a run holds it absolute).
#
# Everything else is thesis_3_7_sim1's: friction vv = 0.065, vc = 0.013; computed torque (3.39)
# Kd = 14, Kp = 49; q_d = (0.5 sin t, 0.7 sin t); one-sided walls Te1 = 5 (q1 - 0.3),
# Te2 = 10 (q2 - 0.3); exact encoders; 20 s; seed 0; RK4 with 2 substeps. Each observer in its
# own closed loop.
#
# What differs, and why:
# - theta is the URDF model's: the 10 inertial parameters of the estimated link(s), pinocchio's
#   order [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] about the joint frame.
#   estimated_links: [link2] estimates the second link (a payload on the tool); link1 keeps its
#   URDF inertia (the truth). The closed form's theta2 = m2 l2^2 = 2 is link2's I_zz here, and
#   its m, m c_x (2, 2) enter M11, M12 through l1 (M11 = I_zz1 + I_zz2 + m2 l1^2 + 2 l1 m c_x cos q2).
# - IEAOB-1 state [q(2), qd(2), theta(10), vv(2), vc(2), Te(2)]: Table 3.1's values for q, qd,
#   friction and T_e; Table 3.1's theta Q (0.0025) on the parameters the planar motion excites
#   (m, m c_x, m c_y, I_zz) with P0 = 1e-4 there (Table 3.1's 1e-2 on all four: the loop diverges
#   at 1.1 s; four parameters are free where the closed form has two), and Q = P0 = 1e-10 on the
#   rest (m c_z, I_xx, I_xy, I_yy, I_xz, I_yz: no torque about z depends on them, so they are
#   unobservable and held).
# Measured (20 s, seed 0): stable, 4 contacts; IEAOB-1 force RMSE 0.375, 0.309 N m
# (thesis_3_7_sim1: 0.358, 0.286), final theta error of m, m c_x, I_zz -8.0 %, -8.7 %, -0.8 %
# (m c_y, truth 0: 0.22); the baselines' figures equal thesis_3_7_sim1's; ~30 s wall time.
# - Nicosia, RTOB, NDO assume the URDF's own inertias (the truth), as the closed-form file's
#   baselines assume theta = [1, 2]; their loops equal thesis_3_7_sim1's
#   (test/scenario/test_urdf_scenarios.py).
# - the plant runs pinocchio's ABA in Python (the compiled plant kernel has the closed-form
#   models only): ~4x slower than thesis_3_7_sim1 per simulated second.
description: "thesis_3_7_sim1 with the planar 2-DOF arm as a URDF (model: urdf, link2 estimated): IEAOB-1 vs Nicosia, RTOB, NDO"
type: single_arm
model: urdf
model_params:
  urdf: ../urdf/planar_2dof.urdf
  estimated_links: [link2]
dt: 0.001
duration_s: 20.0
seed: 0
plant:
  vv: [0.065, 0.065]
  vc: [0.013, 0.013]
  q0: [0.0, 0.0]
  qd0: [0.0, 0.0]
  substeps: 2
sensor:
  resolution: null
  noise_var: 0.0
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
    #   [q1,  q2,  qd1, qd2, m,   mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz, vv1,   vv2,   vc1,   vc2,   Te1, Te2]
    x0: [0.0, 0.0, 0.0, 0.0, 2.0, 2.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 2.0, 0.065, 0.065, 0.013, 0.013, 0.0, 0.0]
    R: [1.0e-7, 1.0e-7]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10,
        0.0025, 0.0025, 0.0025, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.0025,
        1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.5, 0.5]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4,
         1.0e-4, 1.0e-4, 1.0e-4, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-4,
         1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 0.5, 0.5]
  nicosia:
    kind: nicosia
    K1: [20.0, 20.0]
    K2: [500.0, 500.0]
    vv: [0.065, 0.065]
    vc: [0.013, 0.013]
  rtob:
    kind: rtob
    cutoff: 500.0
    vv: [0.065, 0.065]
    vc: [0.013, 0.013]
  ndo:
    kind: ndo
    L: [500.0, 500.0]
    vv: [0.065, 0.065]
    vc: [0.013, 0.013]
runner:
  divergence_bound: 50.0
  merge_gap_s: 0.0
