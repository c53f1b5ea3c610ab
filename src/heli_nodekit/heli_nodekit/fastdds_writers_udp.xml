<?xml version="1.0" encoding="UTF-8"?>
<!-- Every other discovery range (SUBNET, the default): rmw's own discovery, UDP by FASTDDS_BUILTIN_TRANSPORTS,
     each participant announced every 500 ms and the writers' heartbeat every 100 ms, as in
     fastdds_localhost_udp.xml (heli_nodekit/dds.py says why). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="heli_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="heli_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
