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
  </profiles>
</dds>
