<?xml version="1.0" encoding="UTF-8"?>
<!-- Flatsight, every service on one host.
     Shared memory carries the traffic between local processes; its segment holds several of the
     largest frames (2048 x 2048 x 16 bit = 8 MiB), so that a frame is never dropped for want of
     room. Frames also go through data sharing where the endpoints allow it (see docs/topics.md).
     UDPv4 stays on, with default discovery, so that an operator's DDS tool on this machine joins
     with no setup. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>flatsight_shm</transport_id>
        <type>SHM</type>
        <segment_size>67108864</segment_size>
        <port_queue_capacity>1024</port_queue_capacity>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>flatsight_udp</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="flatsight_one_host" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>flatsight_shm</transport_id>
          <transport_id>flatsight_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
