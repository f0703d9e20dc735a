# device parameters for the slave side: the 3-DOF Phantom Omni of thesis_5_3 (joints 1-3).
# Start:
#   device --ros-args --params-file config/nodes/device_slave.yaml -r __ns:=/slave
# Limits: the Phantom Omni's actuators give well under 1 N m per joint; 1.0 N m saturates only a
# faulty command (the thesis_5_3 torques stay far below it, so lockstep runs equal the offline
# runner). Watchdog: 50 control periods without a command -> zero torque plus damping -B qd.
# torque_limits, damping and watchdog_timeout_s can be set at run time, never beyond the hardware
# maxima below (read-only, like role and joint_names). Stamps are checked against the node clock:
# later than future_tolerance_s ahead, or older than the max ages, is rejected and counted.
/slave/device:
  ros__parameters:
    role: slave
    joint_names: [joint1, joint2, joint3]
    torque_limits: [1.0, 1.0, 1.0]
    damping: [0.005, 0.005, 0.005]
    watchdog_timeout_s: 0.05
    # hardware maxima (read-only; one value = every joint)
    max_torque_limits: [1.0]             # N m: torque_limits <= it; a command beyond it is rejected
    max_damping: [0.05]                  # N m s/rad
    max_watchdog_timeout_s: 0.1          # s
    position_lower: [-6.283185307179586] # rad: the encoder's range; a sample outside is rejected
    position_upper: [6.283185307179586]
    future_tolerance_s: 0.005            # s: a stamp ahead of the node clock by more is rejected
    # an older torque_cmd is stale and (if newer than the last accepted one) absent: the safe
    # torque from the next sample on. 0 s = max_command_age_periods control periods, the period
    # being the encoder's smallest sample interval (3 ms at 1 kHz): a command that late is a delayed
    # feedback the damping loop is not designed for
    max_command_age_s: 0.0               # s; 0 = in control periods (below)
    max_command_age_periods: 3.0
    max_sample_age_s: 0.1                # s: an older hw/encoder sample is rejected
    resume_ramp_s: 0.5                   # s: hand-back after the device's safe torque, slew-limited
