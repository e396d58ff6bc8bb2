<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for the hand graph on one host (set as FASTRTPS_DEFAULT_PROFILES_FILE /
     FASTDDS_DEFAULT_PROFILES_FILE by hand-launch, hand-eval, the player, the recorder and the benchmark unless one
     is set already; hand-launch's multi-host mode uses fastdds_multihost.xml instead).

     Loopback only: every transport is confined to this host.  Shared memory carries the data between processes;
     UDPv4 is allowed on the loopback interface only (interface allowlist), the participant's unicast locators are
     127.0.0.1, discovery goes to initial peers on 127.0.0.1 (32 participants per domain) and there is no multicast,
     so no socket is bound to a wildcard or a network address.  With this profile ROS_AUTOMATIC_DISCOVERY_RANGE is
     SYSTEM_DEFAULT (set by the tools): rmw's LOCALHOST setting would add a wildcard locator that opens send sockets
     on every interface.  Participants without the profile (LOCALHOST) still discover these ones.

     Throughput: one 8-camera set is 8 x 640x480 mono8 = 2.4 MB.  Fast DDS's default shared-memory segment per
     participant is 512 kB, so a set does not fit; samples fall back to fragmented UDP, fragments are lost, and the
     reliable protocol only repairs them at the next heartbeat (3 s default).  Measured on this 2-core machine
     (lock-step into a sink process): default 2-9 sets/s with 0.3 s timeouts; 16 MB segment 130 sets/s; heartbeat
     20 ms alone 30 sets/s.  Both are set here. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>hand_shm_16mb</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>hand_udp_loopback</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaces>
        <allowlist>
          <interface name="lo"/>
        </allowlist>
      </interfaces>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="hand_graph_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>hand_shm_16mb</transport_id>
        <transport_id>hand_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <defaultUnicastLocatorList>
        <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
      </defaultUnicastLocatorList>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="hand_graph_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
