# A device's readiness for its own side's controller (topic ready_signed), signed with the session
# key (eaob_teleop/network/auth.py). The device publishes it beside std_msgs/Bool ready only when
# it has an auth_key_file; a controller with a key then takes readiness from this topic only.
builtin_interfaces/Time stamp    # the device's wall clock when sent, strictly increasing per device
bool ready
string mac                       # HMAC-SHA256 (hex) over the role, stamp and ready
