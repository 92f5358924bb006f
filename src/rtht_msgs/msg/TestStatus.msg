# State of the hybrid test. The numerical node (the clock) publishes it at start
# and at the end; any node may publish ABORTED with a reason on a fault it detects.
# Before step 0 every other node of the test announces READY once each of its inputs
# has matched a publisher (the start handshake; node holds its fully qualified name).
uint8 STATE_RUNNING=1
uint8 STATE_FINISHED=2
uint8 STATE_ABORTED=3
uint8 STATE_READY=4

std_msgs/Header header
uint64 step          # last completed step
uint64 total_steps   # steps the test is configured to run
uint8 state
string node          # name of the reporting node
string reason        # human-readable reason (empty while running)
string timing_mode   # timing.mode of the reporting node: lockstep or realtime
