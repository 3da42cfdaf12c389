<?xml version="1.0" encoding="UTF-8"?>
<!-- Multi-host profile: one named interface and unicast peers, no multicast; otherwise the
     tuning of cyclonedds.xml. Set by deploy/launch-actors.sh (or by hand):
       MIXTURE_DDS_INTERFACE  the interface facing the other hosts, e.g. eth0
     The unicast peers (the other hosts' addresses) are appended to CYCLONEDDS_URI as a
     configuration fragment by deploy/multihost.sh:
       CYCLONEDDS_URI="file://.../cyclonedds-multihost.xml,<Discovery><Peers><Peer address=\"10.0.0.2\"/>...</Peers></Discovery>" -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="${MIXTURE_DDS_INTERFACE}"/>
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
