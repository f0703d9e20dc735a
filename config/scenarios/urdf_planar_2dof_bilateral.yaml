# urdf_planar_2dof_bilateral: thesis_4_5_4_small_delay (4.5.4.1, Table 4.6, small time-varying
# delays) with the planar 2-DOF arm given as a URDF (`model: urdf`, config/urdf/planar_2dof.urdf):
# the bilateral example of README "Your own robot".
# A bilateral file has ONE model for both devices (the observers assume the same structure), so
# the URDF arm is the slave and the master alike; it is the closed-form arm of the original file
# (l1 = l2 = 1 m, tip masses 1.0 / 2.0 kg, joints about z, gravity along -z, g = 0; equal to
# eaob_teleop.models.planar_2dof to 1e-9). A relative `urdf:` path resolves against this file's
# folder.
#
# Everything else is thesis_4_5_4_small_delay's (its header has the reasons): friction
# vc = 0.013, vv = 0.065 on both devices; operator T_h = (1, 0.5) (sin t + |sin t|); slave walls
# T_e = 20 (q_s - 0.3); delay law (4.27), P+d reading, Km = Ks = 0.9, Pm = Ps = (1.4, 0.9), one
# sample of velocity delay; delays uniform [0.05, 0.35] s held 0.1 s both ways; master encoder
# noise 1e-7, slave exact; IEAOB-1 on both sides with Q_Te = 100; 20 s; seed 0.
#
# What differs: theta is the URDF model's, the 10 inertial parameters of link2
# ([m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz], truth [2, 2, 0, 0, 0, 0, 2, 0, 0, 2];
# estimated_links: [link2], link1 at its URDF inertia). The master starts at the truth with
# theta and friction held (P0 = Q = 1e-10, as the original); the slave starts 20 % off
# (1.2 x truth: theta 2.4 where the truth is 2, 0 where it is 0; vv 0.078, vc 0.0156) with
# P0 = 1e-2 on what the planar motion excites (m, m c_x, m c_y, I_zz, friction) and 1e-10 on
# the unobservable rest; Q on theta and friction 1e-10 (held after the start), as the original.
# The plants run pinocchio in Python (no compiled kernel for a URDF).
# Measured (20 s, seed 0): stable, contacts (5.49, 8.51), (11.07, 13.98), (18.54, 20.0) s
# (thesis_4_5_4_small_delay: (5.49, 8.51), (10.99, 14.04), (19.02, 20.0)); force RMSE master 0.152,
# 0.075 N m (the same as the original), slave 0.63, 0.29 (0.57, 0.29); the same channel draws;
# ~25 s wall time.
description: "thesis_4_5_4_small_delay with the planar 2-DOF arms as a URDF (model: urdf, link2 estimated): delay law, uniform delays [0.05, 0.35] s"
type: bilateral
model: urdf
model_params:
  urdf: ../urdf/planar_2dof.urdf
  estimated_links: [link2]
dt: 0.001
duration_s: 20.0
seed: 0
plant:
  substeps: 2
  master: {vv: [0.065, 0.065], vc: [0.013, 0.013], q0: [0.0, 0.0]}
  slave: {vv: [0.065, 0.065], vc: [0.013, 0.013], q0: [0.0, 0.0]}
sensor:
  master: {resolution: null, noise_var: 1.0e-7}
  slave: {resolution: null, noise_var: 0.0}
operator: {type: rectified_sine, amplitude: [1.0, 0.5]}
environment:
  - {type: spring_wall, stiffness: [20.0, 20.0], position: [0.3, 0.3]}
controller:
  type: delayed_force_position
  variant: pd
  velocity_delay_steps: 1
  Km: [0.9, 0.9]
  Pm: [1.4, 0.9]
  Ks: [0.9, 0.9]
  Ps: [1.4, 0.9]
channel:
  forward: {delay: {type: uniform, min: 0.05, max: 0.35, hold_s: 0.1}}
  backward: {delay: {type: uniform, min: 0.05, max: 0.35, hold_s: 0.1}}
estimators:
  master:
    kind: ieaob
    order: 1
    #   [q1,  q2,  qd1, qd2, m,   mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz, vv1,   vv2,   vc1,   vc2,   Te1, Te2]
    x0: [0.0, 0.0, 0.0, 0.0, 2.0, 2.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 2.0, 0.065, 0.065, 0.013, 0.013, 0.0, 0.0]
    R: [1.0e-7, 1.0e-7]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10,
        1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10,
        1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 100.0, 100.0]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4,
         1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10,
         1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 0.5, 0.5]
  slave:
    kind: ieaob
    order: 1
    x0: [0.0, 0.0, 0.0, 0.0, 2.4, 2.4, 0.0, 0.0, 0.0, 0.0, 2.4, 0.0, 0.0, 2.4, 0.078, 0.078, 0.0156, 0.0156, 0.0, 0.0]
    R: [1.0e-4, 1.0e-4]
    Q: [1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10,
        1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10,
        1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 100.0, 100.0]
    P0: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4,
         1.0e-2, 1.0e-2, 1.0e-2, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-10, 1.0e-2,
         1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 0.5, 0.5]
runner:
  divergence_bound: 50.0
