# What the link emulator (node link) did to one sample it relayed between the sites;
# the recorder keeps them beside what each side saw.
uint8 FATE_DELIVERED=0
uint8 FATE_DROPPED=1         # lost on the link; the far side holds the previous sample
uint8 FATE_RETRANSMITTED=2   # lost, then delivered again link.retransmit_delay later

std_msgs/Header header   # the sample's own stamp
string topic             # relayed topic (relative name: displacement_demand, physical_feedback)
uint64 step              # the sample's step
uint8 fate
float64 delay            # one-way delay (s): lockstep whole samples; realtime measured on the link's clock
