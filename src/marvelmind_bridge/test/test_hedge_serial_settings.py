"""Parameter validation of the hedge_serial node (no ROS master needed)."""
import pytest

from marvelmind_bridge.ros.hedge_serial_node import validate_settings


def test_defaults():
    s = validate_settings({})
    assert (s.port, s.baud, s.publish_latency, s.ack_waypoints) == \
        ('/dev/ttyACM0', 500000, False, True)
    assert (s.reconnect_interval_s, s.diagnostics_period_s, s.stale_timeout_s) == (1.0, 1.0, 2.0)


def test_overrides():
    s = validate_settings({'port': '/dev/marvelmind', 'baud': 9600, 'publish_latency': True,
                           'reconnect_interval_s': 0.1})
    assert (s.port, s.baud, s.publish_latency, s.reconnect_interval_s) == \
        ('/dev/marvelmind', 9600, True, 0.1)


@pytest.mark.parametrize('params, named', [
    ({'baud': 12345}, 'baud'), ({'baud': True}, 'baud'), ({'port': ''}, 'port'),
    ({'port': 3}, 'port'), ({'reconnect_interval_s': 0.0}, 'reconnect_interval_s'),
    ({'diagnostics_period_s': 'fast'}, 'diagnostics_period_s'),
    ({'stale_timeout_s': 1e6}, 'stale_timeout_s'), ({'publish_latency': 1}, 'publish_latency'),
    ({'baudrate': 9600}, 'baudrate')])
def test_bad_values_name_parameter_value_and_range(params, named):
    with pytest.raises(ValueError) as err:
        validate_settings(params)
    text = str(err.value)
    assert '~' + named in text and repr(list(params.values())[0]) in text
    assert 'accepted' in text
