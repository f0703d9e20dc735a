# One side's state sent to the other side through the (delaying) channel. SI units, joint order as
# in the robot model. send_stamp is the sender's clock when the packet left; the receiver computes
# the delay from it (the laws read remote data as it arrived, never the true remote state).
std_msgs/Header header
uint64 seq                        # monotonically increasing per sender; gaps = lost packets
builtin_interfaces/Time send_stamp
float64[] position                # q (rad)
float64[] velocity                # qd (rad/s)
float64[] acceleration            # qdd (rad/s^2)
float64[] torque                  # torque the receiver's law uses (N m): estimated external or applied
string mac                        # HMAC-SHA256 (hex) of the content under the session key (eaob_teleop/network/auth.py); "" = unsigned
