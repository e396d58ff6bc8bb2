<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for a hand graph spread over several hosts (hand-launch's multi-host mode): the tuning of
     fastdds.xml (16 MB shared-memory segments between processes on one host, 20 ms heartbeat) with Fast DDS's
     builtin network transports kept, so discovery and data reach other hosts as ROS_AUTOMATIC_DISCOVERY_RANGE and
     ROS_STATIC_PEERS say. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>hand_shm_16mb</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="hand_graph_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>hand_shm_16mb</transport_id>
      </userTransports>
    </rtps>
  </participant>
  <data_writer profile_name="hand_graph_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
