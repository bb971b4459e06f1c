<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS settings of the bench's nodes, recorder and replay (loaded through
     FASTRTPS_DEFAULT_PROFILES_FILE unless that is set already). rmw_fastrtps applies the
     ROS QoS (reliable, keep-all, volatile) on top; these are the settings ROS QoS cannot say. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="rths_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <!-- a participant that is there already tells a new one of itself only at its next periodic
               announcement (Fast DDS' default every 3 s): a run's node then waits that long to see a
               peer, or another run on its domain, started before it. 250 ms: seen within some 0.3 s -->
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="rths_writer" is_default_profile="true">
    <qos>
      <reliability>
        <kind>RELIABLE</kind>
        <!-- keep-all: a writer whose readers lag blocks instead of dropping; wait this long
             before failing (Fast DDS' default is 100 ms) -->
        <max_blocking_time><sec>10</sec><nanosec>0</nanosec></max_blocking_time>
      </reliability>
    </qos>
    <times>
      <!-- acknowledgements every 20 ms instead of 3 s: histories stay short and the final
           wait for acknowledgement takes milliseconds -->
      <heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>
      <!-- Fast DDS' default 0 s lets the suppression timer fire at once, so that every sample
           re-arms it and wakes the participant's event thread: one extra thread wake-up per
           sample and reader. 10 ms arms it once per 10 ms (a repair request for a sample
           younger than 10 ms is ignored and repeated at the next heartbeat). Measured +15 %
           steps per second. -->
      <nackSupressionDuration><sec>0</sec><nanosec>10000000</nanosec></nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
