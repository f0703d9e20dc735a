# One estimator step (eaob_teleop.estimation.Estimate), joint order as in the robot model. SI units.
std_msgs/Header header
string estimator          # e.g. ieaob1, ud_ieaob1, nicosia
string role               # master | slave | arm
float64[] position        # q_hat (rad)
float64[] velocity        # qd_hat (rad/s)
float64[] acceleration    # qdd_hat (rad/s^2)
float64[] external_torque # Te_hat (N m)
float64[] external_torque_derivatives  # Te_hat^(1..N-1), row-major (N-1) x n; empty for N = 1
float64[] friction_torque # Tf_hat (N m), (3.18)
float64[] theta           # inertial parameter estimates
float64[] viscous         # vv_hat
float64[] coulomb         # vc_hat
float64[] covariance_diagonal
float64[] innovation      # y - H x_prior
float64 nis               # normalized innovation squared
bool contact              # the observer's own contact detector
bool healthy
