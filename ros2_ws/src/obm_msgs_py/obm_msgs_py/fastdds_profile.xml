<?xml version="1.0" encoding="UTF-8"?>
<!-- obm's Fast DDS profile (obm_msgs_py/middleware.py): only what rmw_fastrtps does not set from the
     ROS QoS. A reliable writer's periodic heartbeat every 50 ms instead of Fast DDS's 3 s, so that a
     reader that lost messages in transit (a starved process) asks for them again within 50 ms, and a
     writer's end-of-run wait for its readers' acknowledgements (nodeutil.flush_publishers) takes
     milliseconds, not seconds. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="obm_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
