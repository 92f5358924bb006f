# How well one node's timing held over the test so far (every loop node publishes it
# about once a second and once at the end of the test; the recorder keeps it).
# Times in milliseconds unless named otherwise.
std_msgs/Header header
string node
string mode                     # timing.mode: lockstep or realtime
float64 rate                    # loop rate (Hz)
uint64 periods                  # periods (loop steps) processed
uint64 overruns                 # periods whose work was not done before the next was due
float64 period_jitter_mean_ms   # |start of a period - its nominal time|, over the periods
float64 period_jitter_p99_ms
float64 period_jitter_max_ms
uint64 late_samples             # inputs that had not arrived when the period needed them
float64 input_age_mean_ms       # age of the newest input used, from the steps the messages carry
float64 input_age_max_ms
float64 loop_latency_p50_ms     # numerical only: demand published -> the feedback that answers it received
float64 loop_latency_p99_ms
float64 loop_latency_max_ms
float64 test_wall_time_s        # wall time from the first to the last step
float64 steps_per_second        # steps over that wall time
uint64 link_samples             # link only: samples it relayed (both directions)
uint64 link_dropped             # link only: samples lost (the far side held the previous one)
uint64 link_retransmitted       # link only: samples lost and delivered again late
float64 link_delay_p50_ms       # link only: one-way delay of the relayed samples, on the link's clock
float64 link_delay_p99_ms
float64 link_delay_max_ms
uint64 rejected_samples         # inputs refused on the wire (non-finite, repeated, out of order, late)
uint64 clamped_commands         # transfer only: commands clamped to the stroke or the speed limit
int64[] overrun_steps           # the steps whose period overran since this node's previous report
int64[] late_steps              # the steps that used an input lockstep would not have used, since the previous report
