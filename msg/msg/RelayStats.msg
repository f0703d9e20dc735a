# Statistics of one direction of the delay relay, published periodically on /relay/stats.
std_msgs/Header header
string direction        # e.g. master_to_slave | slave_to_master
uint64 sent             # packets received from the sender so far
uint64 delivered        # packets forwarded to the receiver so far
uint64 dropped          # packets dropped by the loss model (or late/out of order)
float64 delay_min       # added delay statistics (s) over the delivered packets
float64 delay_mean
float64 delay_max
float64 delay_last
