<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of platoon_ros's discovery server on one host (platoon_ros/cli/discovery.py):
  UDPv4 bound to 127.0.0.1 only, no shared memory, builtin transports off. The server reaches
  every client through UDP, so a shared-memory port left locked by a killed process (Fast DDS 2.14
  then blocks the sender in SharedMemManager::Port::regenerate_port) cannot stop the discovery of
  the whole run; the clients keep fastdds_localhost.xml.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>platoon_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="platoon_localhost_udp" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>platoon_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
