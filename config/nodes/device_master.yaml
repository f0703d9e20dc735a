# device parameters for the master side: the 3-DOF Phantom Omni of thesis_5_3 (joints 1-3).
# Start:
#   device --ros-args --params-file config/nodes/device_master.yaml -r __ns:=/master
# Limits: the Phantom Omni's actuators give well under 1 N m per joint; 1.0 N m saturates only a
# faulty command (the thesis_5_3 torques stay far below it, so lockstep runs equal the offline
# runner). Watchdog: 50 control periods without a command -> zero torque plus damping -B qd.
# torque_limits, damping and watchdog_timeout_s can be set at run time; role and joint_names not.
/master/device:
  ros__parameters:
    role: master
    joint_names: [joint1, joint2, joint3]
    torque_limits: [1.0, 1.0, 1.0]
    damping: [0.005, 0.005, 0.005]
    watchdog_timeout_s: 0.05
