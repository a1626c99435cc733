"""A session's simulated hardware from its session file, resolved once by the session loader.

The session is loaded and checked once (session/description.py); `Session.sim_hardware`
gives the section in the simulated hardware's own format (swimmer_driver sim/schema.py
SimHardwareFile), which knows nothing of the session format. Here: that section as the file
`sim_hardware --config` reads (for a test or tool that starts the process itself) and as the
setup `SimHardware` runs with in this process (the bring-up tools). Pure Python, no ROS.
"""

from __future__ import annotations

from pathlib import Path

from swimmer_bringup.session.description import Session, SessionError, load
from swimmer_driver.sim.configuration import SimSetup, sim_setup, write_sim_config
from swimmer_model.config.schema import Problem


def resolve_sim_config(
    session_path: str | Path,
    overrides: list[str],
    path: Path,
    serial_tcp_port: int | None = None,
    natnet_port: int = 0,
) -> Path:
    """A simulated session file with overrides, resolved into the simulated hardware's file
    at `path`; SessionError (one line per problem) as the runner refuses it."""
    session = _simulated(load(session_path, overrides))
    return write_sim_config(session.sim_hardware(serial_tcp_port, natnet_port), path)


def sim_setup_of(session: Session) -> SimSetup:
    """The simulated hardware's setup of a loaded simulated session, to run it in this
    process: the servo port on a pty, NatNet on any free port."""
    section = _simulated(session).sim_hardware()
    return sim_setup(section, str(session.path), session.calibration)


def _simulated(session: Session) -> Session:
    if not session.simulated:
        problem = Problem(str(session.path), None, 'session.hardware.kind', 'is not sim', 'sim')
        raise SessionError([problem])
    return session
