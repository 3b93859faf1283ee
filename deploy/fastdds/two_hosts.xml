<?xml version="1.0" encoding="UTF-8"?>
<!-- Flatsight, acquisition on an edge box near the camera, extraction and integration on the
     control PC. UDPv4 only, with large socket buffers for fragmented frames.

     Discovery: by default the standard multicast discovery. Where multicast is not allowed
     between the hosts, start a discovery server on the control PC:
         fastdds discovery -i 0 -l <control-pc-ip> -p 11811
     and pick the participant profile "flatsight_two_hosts_client" after setting the server's
     address below (or use the environment variable ROS_DISCOVERY_SERVER=<ip>:11811, which Fast DDS
     reads as well). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>flatsight_udp_large</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>16777216</sendBufferSize>
        <receiveBufferSize>16777216</receiveBufferSize>
        <maxMessageSize>1472</maxMessageSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="flatsight_two_hosts" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>flatsight_udp_large</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <participant profile_name="flatsight_two_hosts_client">
      <rtps>
        <userTransports>
          <transport_id>flatsight_udp_large</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <discoveryProtocol>CLIENT</discoveryProtocol>
            <discoveryServersList>
              <RemoteServer prefix="44.53.00.5f.45.50.52.4f.53.49.4d.41">
                <metatrafficUnicastLocatorList>
                  <locator>
                    <udpv4>
                      <address>127.0.0.1</address>
                      <port>11811</port>
                    </udpv4>
                  </locator>
                </metatrafficUnicastLocatorList>
              </RemoteServer>
            </discoveryServersList>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
