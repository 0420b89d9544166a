"""The shared short GIL switch interval: set while any holder is inside, restored after the last."""

import sys
import threading

import pytest

from gpsg_viz.handover import SWITCH_INTERVAL_S, short_switch_interval


def test_the_interval_is_short_inside_and_restored_after_the_last_holder():
    before = sys.getswitchinterval()
    assert before > SWITCH_INTERVAL_S  # (Python's default is 5 ms)
    entered, leave = threading.Event(), threading.Event()

    def other_holder() -> None:
        with short_switch_interval():
            entered.set()
            leave.wait(5)

    thread = threading.Thread(target=other_holder)
    with short_switch_interval():
        assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL_S)
        thread.start()
        assert entered.wait(5)
    assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL_S)  # the thread holds it
    leave.set()
    thread.join(5)
    assert sys.getswitchinterval() == before


def test_an_error_inside_still_restores_the_interval():
    before = sys.getswitchinterval()
    try:
        with short_switch_interval():
            raise ValueError("boom")
    except ValueError:
        pass
    assert sys.getswitchinterval() == before
