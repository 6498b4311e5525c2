"""StopSignals: a signal sets the flag; the handlers in place before come back afterwards."""

from __future__ import annotations

import os
import signal

import pytest

from tigris_companion.service.signals import StopSignals


@pytest.fixture
def marker_handlers():
    seen = []

    def marker(signum, frame):
        seen.append(signum)

    old = {s: signal.signal(s, marker) for s in (signal.SIGTERM, signal.SIGINT)}
    yield marker, seen
    for s, h in old.items():
        signal.signal(s, h)


def test_sigterm_sets_the_flag_and_previous_handlers_return(marker_handlers):
    marker, seen = marker_handlers
    with StopSignals() as stop:
        assert not stop.requested
        assert signal.getsignal(signal.SIGTERM) is not marker
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.wait(5.0)
        assert stop.signal_name == "SIGTERM"
        assert seen == []  # the old handler did not run
    assert signal.getsignal(signal.SIGTERM) is marker
    assert signal.getsignal(signal.SIGINT) is marker
    os.kill(os.getpid(), signal.SIGTERM)
    assert seen == [signal.SIGTERM]


def test_sigint_does_not_raise_keyboard_interrupt_inside():
    calls = []
    before = signal.getsignal(signal.SIGINT)  # the interpreter's default_int_handler, or SIG_IGN in an xdist worker
    with StopSignals(on_signal=calls.append) as stop:
        os.kill(os.getpid(), signal.SIGINT)
        assert stop.wait(5.0)
        os.kill(os.getpid(), signal.SIGTERM)
    assert stop.signal_number == signal.SIGINT  # the first one is kept
    assert calls == [signal.SIGINT, signal.SIGTERM]
    assert signal.getsignal(signal.SIGINT) is before


def test_handlers_restored_when_the_body_raises(marker_handlers):
    marker, _ = marker_handlers
    with pytest.raises(RuntimeError):
        with StopSignals():
            raise RuntimeError("boom")
    assert signal.getsignal(signal.SIGTERM) is marker


def test_request_from_code():
    with StopSignals() as stop:
        stop.request()
        assert stop.requested and stop.signal_name is None
