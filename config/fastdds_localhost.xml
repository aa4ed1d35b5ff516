<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile that keeps all platoon_ros traffic on this machine: shared memory plus UDPv4
  bound to 127.0.0.1 only, builtin transports off. scripts/ros_env.sh points
  FASTDDS_DEFAULT_PROFILES_FILE (and the older FASTRTPS_DEFAULT_PROFILES_FILE) here and sets
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, so discovery multicast and unicast stay on loopback.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>platoon_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>platoon_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="platoon_localhost" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>platoon_shm</transport_id>
          <transport_id>platoon_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
