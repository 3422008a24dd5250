<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (rmw_fastrtps_cpp) profile for subscribers of Sextant's 2 MiB images: UDP socket
  buffers of 32 MiB instead of the kernel default (208 KiB), so the datagrams of a frame that
  arrive together are not dropped. The kernel caps the request at net.core.rmem_max /
  net.core.wmem_max (docs/nodes.md, "Images that arrive", has the sysctl settings).

    export FASTRTPS_DEFAULT_PROFILES_FILE=/path/to/launch-scripts/dds/fastdds-large-data.xml

  Sextant's writers pace large samples (dds.send_rate_mb_s), so a default subscriber on the same
  host gets the frames without this file; use it on busy hosts, for several image subscribers, or
  across hosts. Tested by nodes/tests/rclpy.rs (images with pacing off and this profile).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>sextant_udp_large</transport_id>
      <type>UDPv4</type>
      <receiveBufferSize>33554432</receiveBufferSize>
      <sendBufferSize>33554432</sendBufferSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>sextant_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="sextant_large_data" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>sextant_shm</transport_id>
        <transport_id>sextant_udp_large</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
