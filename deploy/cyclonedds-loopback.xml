<?xml version="1.0" encoding="UTF-8"?>
<!--
  pianola's default Cyclone DDS configuration: loopback only, nothing leaves the machine.
  Built into the pianola binary (this file is its source); pass another with
  the dds-config flag or PIANOLA_DDS_CONFIG to override.
  @MAX_PARTICIPANT_INDEX@ is replaced with BusOptions::max_participants_per_host - 1 at start.
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <!-- Linux loopback has no multicast: discovery is unicast to the peers below. -->
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
      <!-- A sample up to ~62 KB (a 32-step TransitionBatch is ~50 KB) travels as one DATA message
           instead of 1344-byte fragments: a Fast DDS reader reassembles fragments one at a time. -->
      <FragmentSize>62000B</FragmentSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>@MAX_PARTICIPANT_INDEX@</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <Internal>
      <SocketReceiveBufferSize min="default" max="4MB"/>
      <!-- Lets a writer pack consecutive writes into one message until it flushes. pianola's
           writers flush after every write (a TransitionBatch already fills a message); it stays on
           because the ddsperf baseline of `pianola bench transport` was measured with it. -->
      <WriteBatch>true</WriteBatch>
      <!-- Up to 3 MB unacknowledged per writer (default 500 kB), under the readers' 4 MB socket
           buffers: at 2 MB a writer of 50 KB batches waited for acknowledgements half the time; at
           4 MB a writer without a window of its own (ddsperf) overran its reader now and then. -->
      <Watermarks>
        <WhcHigh>3MB</WhcHigh>
      </Watermarks>
    </Internal>
  </Domain>
</CycloneDDS>
