"""UDP sockets for NatNet: default ports and multicast group, and multicast setup."""

from __future__ import annotations

import socket

DEFAULT_COMMAND_PORT = 1510
DEFAULT_DATA_PORT = 1511
DEFAULT_MULTICAST_GROUP = '239.255.42.99'
ANY_ADDRESS = '0.0.0.0'
MAX_DATAGRAM = 65535 + 4  # the largest payload a 16-bit header size allows, plus the header
RECEIVE_BUFFER_BYTES = 1 << 20  # room for a burst of frames while the poller is busy


def udp_socket(address: str, port: int, *, reuse: bool = False) -> socket.socket:
    """A non-blocking UDP socket bound to (address, port); port 0 picks a free one."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    try:
        if reuse:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        sock.bind((address, port))
        sock.setblocking(False)
    except OSError:
        sock.close()
        raise
    return sock


def join_multicast(sock: socket.socket, group: str, interface: str) -> None:
    """Receive `group` on the interface with address `interface` (0.0.0.0: the kernel's choice)."""
    membership = socket.inet_aton(group) + socket.inet_aton(interface)
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, membership)


def send_multicast_from(sock: socket.socket, interface: str, ttl: int) -> None:
    """Send multicast out of the interface with address `interface`, looped back to local
    listeners, travelling at most `ttl` hops."""
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(interface))
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, ttl)
