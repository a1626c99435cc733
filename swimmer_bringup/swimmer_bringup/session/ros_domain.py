"""A free ROS_DOMAIN_ID for a simulated session, held for as long as the session runs.

Two runners on one machine must never share a domain, and neither may take a domain that
something else (another test run, a console) is using. A domain is taken when its lock file
(in the system's temp folder) is held by no runner and no DDS participant has bound the
domain's discovery unicast ports (Fast DDS and Cyclone DDS both use the RTPS well-known
ports: 7400 + 250 * domain + 10 + 2 * participant). The lock is an flock, so it is released
when the runner ends, even by SIGKILL. Pure: no rclpy.
"""

import contextlib
import fcntl
import os
import socket
import tempfile
from pathlib import Path

from swimmer_bringup.session.schema import MAX_DOMAIN_ID

PORT_BASE, DOMAIN_GAIN, UNICAST_OFFSET, PARTICIPANT_GAIN = 7400, 250, 10, 2  # RTPS spec 9.6.1.1
PARTICIPANTS_PROBED = 4  # participant ids whose ports are probed per domain
LOCK_DIR = Path(tempfile.gettempdir()) / 'swimmer-ros-domains'


class DomainUnavailable(RuntimeError):
    """No domain could be taken; the message says why."""


class DomainLease:
    """A domain id held by this process until `release()` (or its death)."""

    def __init__(self, domain_id: int, lock: int | None) -> None:
        self.domain_id = domain_id
        self._lock = lock

    def release(self) -> None:
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None


def in_use(domain_id: int) -> bool:
    """Whether a DDS participant has bound one of the domain's first unicast ports."""
    for participant in range(PARTICIPANTS_PROBED):
        port = PORT_BASE + DOMAIN_GAIN * domain_id + UNICAST_OFFSET + PARTICIPANT_GAIN * participant
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            try:
                probe.bind(('0.0.0.0', port))
            except OSError:
                return True
    return False


def take_free_domain(avoid: set[int] = frozenset()) -> DomainLease:
    """Lock and return a domain in 1..MAX_DOMAIN_ID that nobody uses, starting at one that
    depends on the process id (so concurrent runners rarely try the same one first)."""
    try:
        LOCK_DIR.mkdir(mode=0o777, exist_ok=True)
    except OSError as error:
        raise DomainUnavailable(f'{LOCK_DIR}: {error.strerror}') from None
    start = os.getpid() % MAX_DOMAIN_ID
    for offset in range(MAX_DOMAIN_ID):
        domain = 1 + (start + offset) % MAX_DOMAIN_ID
        if domain in avoid:
            continue
        lock = _lock(domain)
        if lock is None:
            continue
        if in_use(domain):
            os.close(lock)
            continue
        return DomainLease(domain, lock)
    raise DomainUnavailable(f'every ROS domain 1..{MAX_DOMAIN_ID} is in use on this machine')


def _lock(domain: int) -> int | None:
    try:
        fd = os.open(LOCK_DIR / f'{domain}.lock', os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        return None  # another user's lock file we may not open: that domain is theirs
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    with contextlib.suppress(OSError):
        os.set_inheritable(fd, False)
    return fd
