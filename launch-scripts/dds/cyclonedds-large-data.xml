<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Cyclone DDS (rmw_cyclonedds_cpp, or the Python cyclonedds binding) configuration for
  subscribers of Sextant's 2 MiB images: a socket receive buffer of at least 4 MB (the kernel caps
  it at net.core.rmem_max; docs/nodes.md, "Images that arrive", has the sysctl settings).

    export CYCLONEDDS_URI=file:///path/to/launch-scripts/dds/cyclonedds-large-data.xml

  Tested by nodes/tests/interop.rs (tests/interop/cyclone_peer.py reads this file).
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <Internal>
      <SocketReceiveBufferSize min="4MB"/>
    </Internal>
  </Domain>
</CycloneDDS>
