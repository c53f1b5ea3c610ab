<?xml version="1.0" encoding="UTF-8"?>
<!-- Every other discovery range (SUBNET, the default): rmw's own discovery, UDP by FASTDDS_BUILTIN_TRANSPORTS,
     and the writers' heartbeat as in fastdds_localhost_udp.xml (heli_nodekit/dds.py says why). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="heli_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
