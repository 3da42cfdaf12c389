<?xml version="1.0" encoding="UTF-8"?>
<!-- Single-host profile: loopback only, tuned for multi-MiB samples (design §3). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
      <FragmentSize>63000B</FragmentSize>
    </General>
    <Discovery>
      <!-- A killed process's readers and writers are declared gone after this long. -->
      <LeaseDuration>2s</LeaseDuration>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <Internal>
      <SocketReceiveBufferSize min="8MiB"/>
      <SocketSendBufferSize min="8MiB"/>
      <Watermarks>
        <WhcHigh>8MiB</WhcHigh>
      </Watermarks>
    </Internal>
    <Sizing>
      <ReceiveBufferSize>8MiB</ReceiveBufferSize>
    </Sizing>
  </Domain>
</CycloneDDS>
