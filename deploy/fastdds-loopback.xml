<?xml version="1.0" encoding="UTF-8"?>
<!--
  pianola's default Fast DDS 2.9 participant profile: loopback only, nothing leaves the machine.
  Built into the pianola binary (this file is its source); pass another profiles file with
  the dds-config flag or PIANOLA_DDS_CONFIG. pianola creates its participant from the profile named
  "pianola_participant". @MAX_PARTICIPANT_INDEX@ is replaced at start (see the Cyclone file).

  Tuning (platform notes): Fast DDS defaults give only 1-2k samples/s of 10 KB because OS-default
  socket buffers overflow and every repair then waits for the 3 s heartbeat. pianola's writers set a
  50 ms heartbeat in code; the buffers are raised here.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>pianola_udp_loopback</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
      <maxInitialPeersRange>@MAX_PARTICIPANT_INDEX_PLUS_ONE@</maxInitialPeersRange>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="pianola_participant">
    <rtps>
      <userTransports>
        <transport_id>pianola_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <sendSocketBufferSize>4194304</sendSocketBufferSize>
      <listenSocketBufferSize>4194304</listenSocketBufferSize>
      <builtin>
        <!-- Announce this participant every 0.5 s (default 3 s): a newly started process is then
             discovered within about half a second instead of at the others' next announcement. -->
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>500000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
        <initialPeersList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
