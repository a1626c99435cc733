"""Where a session's rig is for the tools that talk to it before any node runs (the runner's
preflight, bind, calibrate): the servo port and the NatNet client's configuration. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

from swimmer_bringup.session.description import Session
from swimmer_driver.natnet.client import ClientConfig


@dataclass(frozen=True)
class RigEndpoints:
    """The servo port URL and how to reach Motive."""

    serial_port: str
    natnet: ClientConfig


def sim_rig_endpoints(serial: str, natnet_port: int) -> RigEndpoints:
    """A simulated lab's endpoints on loopback: its serial URL and NatNet command port."""
    return RigEndpoints(
        serial, ClientConfig('127.0.0.1', natnet_port, multicast=False, local_address='127.0.0.1')
    )


def rig_endpoints(session: Session, sim_serial: str = '', sim_natnet_port: int = 0) -> RigEndpoints:
    """The real hardware's endpoints, or the simulated lab's (its serial URL, NatNet port)."""
    if session.simulated:
        return sim_rig_endpoints(sim_serial, sim_natnet_port)
    real = session.real_endpoints()
    multicast = bool(real.natnet_multicast)
    config = ClientConfig(
        real.natnet_server,
        real.natnet_command_port,
        real.natnet_data_port,
        multicast=multicast,
        **({'multicast_group': real.natnet_multicast} if multicast else {}),
        local_address=real.natnet_local,
    )
    return RigEndpoints(real.serial_port, config)
