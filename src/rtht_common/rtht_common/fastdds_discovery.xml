<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The RtHT toolkit's Fast DDS participant profile (rtht_common.discovery selects it through
  FASTRTPS_DEFAULT_PROFILES_FILE unless a profile of the user's own is set).

  Its one setting: every participant announces itself every 0.2 s instead of Fast DDS's 3 s.
  A participant that joins a running graph is often seen by the others only at their next
  announcement, so with the default a node (or `ros2` without its daemon) can wait up to 3 s
  before it sees the graph. The lease (how long a silent participant is kept) stays
  Fast DDS's 20 s; ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_STATIC_PEERS apply on top of this.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="rtht_fast_discovery" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>200000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
