"""DDS on the loopback interface only, for a simulated session's processes.

A simulated session never needs the network, yet Fast DDS opens its sockets on every
interface (0.0.0.0 and the machine's address), ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
included: that limits discovery, and rmw_fastrtps then adds a UDP transport of its own on
every interface. So the session's children get a Fast DDS profile, written into the run
directory, that the RMW applies as it is (ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT):
shared memory and UDPv4 on 127.0.0.1 only, discovery by unicast to the peers on 127.0.0.1
(as LOCALHOST does, so a LOCALHOST peer on the same domain still sees the session). Another
RMW is left as configured. Pure Python.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

PROFILE_FILE = 'fastdds_loopback.xml'  # in the run directory
FAST_DDS_RMWS = ('rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')
DEFAULT_RMW = 'rmw_fastrtps_cpp'  # ROS 2 Jazzy's, when RMW_IMPLEMENTATION is not set
MAX_PEERS = 32  # participants found on this host (rmw_fastrtps's LOCALHOST range)
PROFILE = f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- a simulated session: DDS on loopback only (swimmer_bringup.session.loopback_dds) -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>loopback_udp</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>{MAX_PEERS}</maxInitialPeersRange>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>shared_memory</transport_id>
      <type>SHM</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="swimmer_loopback" is_default_profile="true">
    <rtps>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
      <userTransports>
        <transport_id>shared_memory</transport_id>
        <transport_id>loopback_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""


def loopback_environment(run_dir: Path, environ: Mapping[str, str]) -> dict[str, str]:
    """The variables that keep Fast DDS on 127.0.0.1 (the profile written into `run_dir`);
    {} when the children run another RMW."""
    if environ.get('RMW_IMPLEMENTATION', DEFAULT_RMW) not in FAST_DDS_RMWS:
        return {}
    path = run_dir / PROFILE_FILE
    path.write_text(PROFILE)
    return {
        'FASTRTPS_DEFAULT_PROFILES_FILE': str(path),  # Fast DDS 2 (Jazzy)
        'FASTDDS_DEFAULT_PROFILES_FILE': str(path),  # Fast DDS 3
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',  # the profile as it is
    }
