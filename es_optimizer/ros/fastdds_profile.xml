<?xml version="1.0" encoding="UTF-8" ?>
<!--
  es_ros2's Fast DDS profile: every es node points Fast DDS at this file before DDS starts,
  unless FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE already names one
  (es_optimizer/ros/dds.py; why: docs/scaling.md, "Lost samples and heartbeats").

  A RELIABLE writer repairs a lost sample (or fragment) when a reader answers its next periodic
  heartbeat; Fast DDS sends one every 3 s by default, so each loss cost a whole 3 s. Losses are
  routine here: a 1.3 MB generation centre to dozens of evaluators, or ten 667 KB post-evaluation
  genomes sent at once, overflow socket buffers and shared-memory ports. At 0.1 s a loss costs
  about 0.1 s.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="es_ros2_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
