"""raise_thread_priority: what the system grants is taken and said; what it refuses never
fails the caller. Each grant is made on a throwaway thread, never the test's own."""

import os
import sys
import threading

import pytest

from swimmer_model.thread_priority import GIL_SWITCH_INTERVAL, Granted, raise_thread_priority


@pytest.fixture(autouse=True)
def switch_interval():
    """The interpreter's switch interval as it was, after each test."""
    before = sys.getswitchinterval()
    yield
    sys.setswitchinterval(before)


def on_a_thread(call):
    """`call(native id)` on a fresh thread; its result and the thread's policy and nice."""
    out = []

    def run():
        tid = threading.get_native_id()
        granted = call(tid)
        out.append((granted, os.sched_getscheduler(tid), os.getpriority(os.PRIO_PROCESS, tid)))

    thread = threading.Thread(target=run)
    thread.start()
    thread.join()
    return out[0]


def refuse(*_args):
    raise PermissionError(1, 'Operation not permitted')


def test_the_calling_thread_gets_what_the_system_grants_and_the_result_says_it():
    granted, policy, nice = on_a_thread(lambda _tid: raise_thread_priority())
    if granted.policy in ('SCHED_FIFO', 'SCHED_RR'):
        assert policy == getattr(os, granted.policy)
        assert 1 <= granted.level <= os.sched_get_priority_max(policy)
        assert str(granted) == (
            f'{granted.policy} priority {granted.level}, GIL switch interval 0.5 ms'
        )
    else:
        assert policy == os.SCHED_OTHER and nice == granted.level


def test_a_real_time_priority_capped_for_threads_that_share_the_gil():
    granted, policy, _ = on_a_thread(lambda _tid: raise_thread_priority(highest=1))
    if granted.policy in ('SCHED_FIFO', 'SCHED_RR'):
        assert granted.level == 1 and policy == getattr(os, granted.policy)


def test_another_thread_by_its_native_id():
    started, done = threading.Event(), threading.Event()
    ids = []

    def idle():
        ids.append(threading.get_native_id())
        started.set()
        done.wait()

    thread = threading.Thread(target=idle)
    thread.start()
    started.wait()
    try:
        granted = raise_thread_priority(ids[0])
        if granted.policy in ('SCHED_FIFO', 'SCHED_RR'):
            assert os.sched_getscheduler(ids[0]) == getattr(os, granted.policy)
        assert os.sched_getscheduler(threading.get_native_id()) == os.SCHED_OTHER  # not ours
    finally:
        done.set()
        thread.join()


def test_no_real_time_policy_permitted_gives_the_lowest_nice_permitted(monkeypatch):
    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    monkeypatch.setattr(os, 'getpriority', lambda _which, _who: 0)
    set_to = []

    def down_to_minus_5(which, who, nice):  # as an RLIMIT_NICE of 25 allows
        if nice < -5:
            refuse()
        set_to.append((which, who, nice))

    monkeypatch.setattr(os, 'setpriority', down_to_minus_5)
    granted, _, _ = on_a_thread(raise_thread_priority)
    assert granted == Granted('nice', -5)
    assert len(set_to) == 1 and set_to[0][::2] == (os.PRIO_PROCESS, -5)
    assert set_to[0][1] != threading.get_native_id()  # the calling thread's, not this one's
    assert str(granted) == 'nice -5 (no real-time policy permitted), GIL switch interval 0.5 ms'


def test_nothing_permitted_leaves_the_thread_as_it_was_and_says_so(monkeypatch):
    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    monkeypatch.setattr(os, 'setpriority', refuse)
    granted, policy, nice = on_a_thread(raise_thread_priority)
    assert granted == Granted('unchanged', nice) and policy == os.SCHED_OTHER
    assert str(granted) == (
        f'priority unchanged at nice {nice} (nothing higher permitted), GIL switch interval 0.5 ms'
    )


def test_the_gil_switch_interval_is_shortened_never_lengthened():
    sys.setswitchinterval(0.005)  # the interpreter's default
    granted, _, _ = on_a_thread(raise_thread_priority)
    assert sys.getswitchinterval() == pytest.approx(GIL_SWITCH_INTERVAL, abs=2e-6)
    assert granted.switch_interval == pytest.approx(GIL_SWITCH_INTERVAL, abs=2e-6)
    sys.setswitchinterval(0.0001)  # shorter already: kept
    granted, _, _ = on_a_thread(raise_thread_priority)
    assert granted.switch_interval == pytest.approx(0.0001, abs=2e-6) == sys.getswitchinterval()
