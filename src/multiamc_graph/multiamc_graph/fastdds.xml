<?xml version="1.0" encoding="UTF-8" ?>
<!-- multiamc default Fast DDS participant profile: a new participant announces itself 20 times at 50 ms,
     then every 0.5 s, so that a node (re)started next to running ones is discovered in well under a second
     (Fast DDS defaults: 5 at 100 ms, then every 3 s, measured 0-2.5 s). Used unless
     FASTRTPS_DEFAULT_PROFILES_FILE names another file. A participant silent for 3 s (a killed node) is dropped,
     instead of after Fast DDS's default 20 s, so that a restarted node is not confused with the dead one.
     A writer asks its readers every 0.1 s (Fast DDS's default: 3 s) what they lack: a reader that lost samples
     (a stalled recorder whose shared-memory port overflowed) has them resent within a fraction of a second,
     before the node, its writers' history with it, goes at the end of the run. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="multiamc" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          <initialAnnouncements>
            <count>20</count>
            <period><nanosec>50000000</nanosec></period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="multiamc_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
