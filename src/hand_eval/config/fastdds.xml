<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for the hand graph (set as FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE by
     hand-launch, hand-eval, the player and the benchmark unless already set).

     Why: one 8-camera set is 8 x 640x480 mono8 = 2.4 MB.  Fast DDS's default shared-memory segment per participant
     is 512 kB, so a set does not fit; samples fall back to fragmented UDP on loopback, fragments are lost, and the
     reliable protocol only repairs them at the next heartbeat (3 s default).  Measured on this 2-core machine
     (python -m hand_eval.bench runs=transport, lock-step into a sink process): default 2-9 sets/s with 0.3 s
     timeouts; 16 MB segment 130 sets/s; heartbeat 20 ms alone 30 sets/s.  Both are set here.  UDP stays enabled
     (builtin transports), so multi-host graphs keep working; SHM is used only between processes on one host. -->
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
