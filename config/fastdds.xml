<?xml version="1.0" encoding="UTF-8" ?>
<!--
  tmkit's Fast DDS profile (env.sh points FASTRTPS_DEFAULT_PROFILES_FILE here unless you chose
  a profile yourself). It changes one thing: every participant announces itself every 0.25 s
  instead of Fast DDS's 3 s, so a process that starts (tmkit world, tmkit request, a node)
  finds the running nodes within a fraction of a second, where it waited up to 3 s for the
  next announcement about half the time. Transports are rmw_fastrtps's own: with
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST everything stays on loopback.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="tmkit_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>250000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
