<?xml version="1.0" encoding="UTF-8" ?>
<!--
  es_ros2's Fast DDS profile where discovery stays on this machine
  (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, what es-evolve and es-experiment set without
  -\-network): fastdds_profile.xml's writer setting, and a UDP transport that announces each
  participant to the first 128 participant slots of 127.0.0.1 instead of the 32 that
  rmw_fastrtps gives its own (es_optimizer/ros/dds.py; why: docs/scaling.md, "Fast DDS on
  localhost").

  Under LOCALHOST, rmw_fastrtps replaces the built-in transports by shared memory and a UDP
  transport with maxInitialPeersRange = 32, appended after the transports of this profile, and
  127.0.0.1 as the only initial peer. Fast DDS expands that peer to the discovery ports of
  participant slots 0 … range − 1 for each transport, and allocates slots machine-wide (all
  domains). Two participants whose slots are both 32 or more never announced themselves to
  each other and never met: the 33rd evaluator of `es-evolve -\-evaluators 64` never found its
  optimizer. With this transport every participant announces itself to the slots 0 … 127.
  Off LOCALHOST it is not used (Fast DDS's built-in UDP transport finds peers by multicast;
  a second UDP transport there would receive every multicast announcement twice).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>es_ros2_localhost_udp</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>128</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="es_ros2_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>es_ros2_localhost_udp</transport_id>
      </userTransports>
    </rtps>
  </participant>
  <data_writer profile_name="es_ros2_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
