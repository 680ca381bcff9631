"""The node settings of marvelmind_bridge: defaults from the config YAML, the unified error text,
and the component settings they build (no second set of defaults that could drift)."""
import dataclasses

import pytest

from mecanum_common.settings import ParameterError

from marvelmind_bridge.estimation.clock_sync import ClockSyncSettings
from marvelmind_bridge.estimation.cv_filter import CvSettings
from marvelmind_bridge.estimation.ekf import EkfSettings
from marvelmind_bridge.estimation.ingest import IngestSettings
from marvelmind_bridge.estimation.motion_heading import MotionHeadingSettings
from marvelmind_bridge.hedgehogs import RobotHedgehog
from marvelmind_bridge.settings import (HedgeBridgeSettings, HedgeSerialSettings,
                                        SimHedgehogsSettings)
from marvelmind_bridge.sim.hedge_sim import SimConfig


def test_hedge_serial_defaults_come_from_its_yaml():
    s = HedgeSerialSettings.from_dict({})
    assert (s.port, s.baud, s.publish_latency, s.ack_waypoints) == \
        ('/dev/ttyACM0', 500000, False, True)
    assert (s.reconnect_interval_s, s.diagnostics_period_s, s.stale_timeout_s) == (1.0, 1.0, 2.0)


def test_hedge_serial_overrides():
    s = HedgeSerialSettings.from_dict({'port': '/dev/marvelmind', 'baud': 9600,
                                       'publish_latency': True, 'reconnect_interval_s': 0.1})
    assert (s.port, s.baud, s.publish_latency, s.reconnect_interval_s) == \
        ('/dev/marvelmind', 9600, True, 0.1)


@pytest.mark.parametrize('settings_class, params, named', [
    (HedgeSerialSettings, {'baud': 12345}, 'baud'),
    (HedgeSerialSettings, {'baud': True}, 'baud'),
    (HedgeSerialSettings, {'port': ''}, 'port'),
    (HedgeSerialSettings, {'port': 3}, 'port'),
    (HedgeSerialSettings, {'reconnect_interval_s': 0.0}, 'reconnect_interval_s'),
    (HedgeSerialSettings, {'diagnostics_period_s': 'fast'}, 'diagnostics_period_s'),
    (HedgeSerialSettings, {'stale_timeout_s': 1e6}, 'stale_timeout_s'),
    (HedgeSerialSettings, {'publish_latency': 1}, 'publish_latency'),
    (HedgeSerialSettings, {'baudrate': 9600}, 'baudrate'),
    (HedgeBridgeSettings, {'latency_s': -0.1}, 'latency_s'),
    (HedgeBridgeSettings, {'heading_source': 'compass'}, 'heading_source'),
    (HedgeBridgeSettings, {'topics': []}, 'topics'),
    (HedgeBridgeSettings, {'topics': ['hedge_imu_raw']}, 'topics'),
    (HedgeBridgeSettings, {'robot_hedgehogs': [{'address': 0}]}, 'robot_hedgehogs'),
    (HedgeBridgeSettings, {'arena': [1.0, 0.0, 0.0, 1.0]}, 'arena'),
    (HedgeBridgeSettings, {'history_s': 0.04}, 'history_s'),
    (HedgeBridgeSettings, {'latency': 0.05}, 'latency'),
    (SimHedgehogsSettings, {'total_rate_hz': 0.0}, 'total_rate_hz'),
    (SimHedgehogsSettings, {'outlier_max_m': 0.1}, 'outlier_max_m'),
    (SimHedgehogsSettings, {'reboot_at_s': -1.0}, 'reboot_at_s'),
])
def test_bad_values_name_parameter_value_and_range(settings_class, params, named):
    with pytest.raises(ParameterError) as err:
        settings_class.from_dict(params, namespace='/node/')
    text = str(err.value)
    value = params[named]
    assert text.startswith('parameter /node/%s = %r is invalid: accepted ' % (named, value)), text


def test_bridge_defaults_build_the_component_settings():
    s = HedgeBridgeSettings.from_dict({})
    ingest = s.ingest_settings()
    assert ingest.robot_hedgehogs == [RobotHedgehog(5, 0.0, 0.0)]
    assert (ingest.latency_s, ingest.initial_yaw_rad, ingest.stale_timeout_s) == (0.05, 0.0, 1.0)
    assert s.clock_settings().jump_threshold_s == 0.15
    assert s.track_settings().timeout_s == 2.0
    assert s.validator().arena == (-0.5, 2.5, -0.5, 2.5)
    assert s.topics == ['hedge_pos_ang']


@pytest.mark.parametrize('built, code_default', [
    (lambda s: s.ingest_settings(), IngestSettings()),
    (lambda s: s.ekf_settings(), EkfSettings()),
    (lambda s: s.track_settings(), CvSettings()),
    (lambda s: s.motion_settings(), MotionHeadingSettings()),
    (lambda s: s.clock_settings(), ClockSyncSettings()),
])
def test_component_code_defaults_equal_the_yaml(built, code_default):
    """The unit tests construct components with their code defaults: those must be the YAML's."""
    def plain(settings):
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(settings).items()}
    assert plain(built(HedgeBridgeSettings.from_dict({}))) == plain(code_default)


def test_sim_config_code_defaults_equal_the_yaml():
    from_yaml = dataclasses.asdict(SimHedgehogsSettings.from_dict({}).sim_config())
    assert from_yaml == dataclasses.asdict(SimConfig())


def test_sim_reboot_option():
    config = SimHedgehogsSettings.from_dict({'reboot_at_s': 6.0}).sim_config()
    assert (config.reboot_at_s, config.reboot_clock_start_ms) == (6.0, 300)
