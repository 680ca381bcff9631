"""HeartbeatWatchdog: stopped before the first command, trips at the timeout, resumes, uptime wrap."""
import pytest

from watchdog import HeartbeatWatchdog


def test_stopped_until_the_first_command():
    dog = HeartbeatWatchdog(250)
    assert dog.expired(0)
    assert dog.feed(10) is True        # the first command ends the initial stop
    assert not dog.expired(10)


def test_trips_exactly_at_the_timeout_and_recovers_on_the_next_command():
    dog = HeartbeatWatchdog(250)
    dog.feed(1000)
    assert not dog.expired(1249)
    assert dog.expired(1250)
    assert dog.trips == 1
    assert dog.expired(1300)
    assert dog.trips == 1              # one trip per stop, not per check
    assert dog.feed(1400) is True
    assert not dog.expired(1401)
    assert dog.feed(1450) is False     # an ordinary heartbeat


def test_uptime_wrap_does_not_trip_early_or_late():
    dog = HeartbeatWatchdog(250)
    start = 2**32 - 100
    dog.feed(start)
    assert not dog.expired((start + 249) % 2**32)
    assert dog.expired((start + 250) % 2**32)


def test_rejects_a_non_positive_timeout():
    with pytest.raises(ValueError):
        HeartbeatWatchdog(0)
