"""Raise one thread's scheduling priority as far as the system lets this user.

For the threads whose cadence matters beside other work (the servo driver's frame pump, a
mocap input): a real-time policy (SCHED_FIFO, else SCHED_RR) at the highest priority
granted, else the lowest nice value the user may set (per thread on Linux), else nothing.
It never fails: what was not permitted is skipped, and the result says what was granted,
for one log line. Linux semantics; elsewhere the calls that do not exist are skipped.

A Python thread that the kernel wakes on time still needs the GIL, and another thread holds
it for up to the interpreter's switch interval (5 ms by default) before handing it over: the
switch interval is shortened to GIL_SWITCH_INTERVAL too (process-wide, never lengthened).
"""

from __future__ import annotations

import os
import resource
import sys
import threading
from typing import NamedTuple

NICE_LOWEST = -20
"""The lowest nice value there is."""
GIL_SWITCH_INTERVAL = 0.0005
"""[s] the longest another thread keeps the GIL from a thread that wants it."""


class Granted(NamedTuple):
    """What a thread got: a policy name ('SCHED_FIFO', 'SCHED_RR', 'nice' or 'unchanged'),
    its level (the real-time priority, or the nice value) and the GIL switch interval [s]."""

    policy: str
    level: int
    switch_interval: float = GIL_SWITCH_INTERVAL

    def __str__(self) -> str:
        gil = f', GIL switch interval {self.switch_interval * 1e3:.3g} ms'
        if self.policy == 'nice':
            return f'nice {self.level} (no real-time policy permitted){gil}'
        if self.policy == 'unchanged':
            return f'priority unchanged at nice {self.level} (nothing higher permitted){gil}'
        return f'{self.policy} priority {self.level}{gil}'


def _real_time_priorities(policy: int, highest: int | None) -> list[int]:
    """The priorities to try for `policy`, highest first: its maximum or `highest`
    (privileged users may take it), then the user's RLIMIT_RTPRIO if that is lower."""
    top = os.sched_get_priority_max(policy)
    top = top if highest is None else min(top, highest)
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    limited = top if soft == resource.RLIM_INFINITY else min(top, soft)
    return [p for p in dict.fromkeys((top, limited)) if p >= os.sched_get_priority_min(policy)]


def _real_time(thread_id: int, highest: int | None) -> Granted | None:
    """SCHED_FIFO, else SCHED_RR, at the highest priority granted (at most `highest`);
    None if neither is."""
    if not hasattr(os, 'sched_setscheduler'):
        return None
    for name in ('SCHED_FIFO', 'SCHED_RR'):
        policy = getattr(os, name)
        for priority in _real_time_priorities(policy, highest):
            try:
                os.sched_setscheduler(thread_id, policy, os.sched_param(priority))
            except OSError:  # PermissionError: not this user's to take
                continue
            return Granted(name, priority)
    return None


def _lowest_nice(thread_id: int) -> Granted:
    """The lowest nice value this user may give the thread (unchanged if none lower)."""
    current = os.getpriority(os.PRIO_PROCESS, thread_id)
    for nice in range(NICE_LOWEST, current):
        try:
            os.setpriority(os.PRIO_PROCESS, thread_id, nice)
        except OSError:
            continue
        return Granted('nice', nice)
    return Granted('unchanged', current)


def raise_thread_priority(thread_id: int | None = None, *, highest: int | None = None) -> Granted:
    """Raise the scheduling priority of the thread `thread_id` (a native thread id; default
    the calling thread) as far as permitted: real-time first (at most priority `highest`;
    None: the policy's maximum), else the lowest nice. Threads it starts later inherit it;
    the GIL switch interval becomes at most GIL_SWITCH_INTERVAL. Never raises for a
    refusal; returns what was granted."""
    if thread_id is None:
        thread_id = threading.get_native_id()
    sys.setswitchinterval(min(sys.getswitchinterval(), GIL_SWITCH_INTERVAL))
    granted = _real_time(thread_id, highest)
    if granted is None:
        granted = _lowest_nice(thread_id) if hasattr(os, 'setpriority') else Granted('unchanged', 0)
    return granted._replace(switch_interval=sys.getswitchinterval())
