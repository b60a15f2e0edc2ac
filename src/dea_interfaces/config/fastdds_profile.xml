<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS settings for the suite's nodes (Fast DDS 2.14, ROS 2 Jazzy's rmw_fastrtps_cpp).
  Used when FASTRTPS_DEFAULT_PROFILES_FILE names this file: env.sh and the processes the
  sweep, the tests and the benchmarks start set it unless it is set already.

  leaseAnnouncement 0.5 s instead of 3 s. A participant that joins while the others are
  within their first seconds (the sweep starts the plant about a second after the rest of
  a run) was matched with them only at their next periodic announcement: 2.4-3.1 s after it
  came up in every run of a sweep, against 0.1-0.5 s with this profile (measured, see
  docs/realtime.md). Announcements are one small datagram per participant and period.

  heartbeatPeriod 0.1 s instead of 3 s (reliable writers). A reader acknowledges, and asks
  for what it missed, only when a heartbeat comes, so a node that waits at its exit for its
  last messages' acknowledgements (dea_interfaces.node_runtime) waited up to 3 s: 2.84-2.88 s
  in 10 of 10 waits here against 0.03-0.08 s with this profile (measured, see
  docs/realtime.md), and its 1 s wait gave up on two in three. A message the recorder's
  socket missed on a loaded machine was then lost with the exiting publisher instead of
  being sent again. A writer sends heartbeats only while a reader has not acknowledged all
  it holds: at 1 kHz, ten small datagrams per second and reader.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="dea_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="dea_data_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
