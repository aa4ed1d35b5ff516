<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of a platoon_ros run with a discovery server on one host (platoon_ros/cli/
  discovery.py): UDPv4 bound to 127.0.0.1 only, no shared memory, builtin transports off. Its
  processes and its server use it instead of fastdds_localhost.xml: Fast DDS 2.14's shared-memory
  transport blocked a 50-vehicle run for good, regenerating a port it took for a zombie under a
  lock nobody released.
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
