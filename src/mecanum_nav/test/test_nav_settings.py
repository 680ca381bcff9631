"""Unit tests of the node settings (defaults from the YAML only, ranges, unknown keys)."""
import dataclasses

import pytest

from mecanum_common.settings import ParameterError, load_defaults
from mecanum_nav.node_settings import MissionMonitorSettings, MpcDcbfSettings, \
    SimObstaclesSettings

ALL = (MpcDcbfSettings, MissionMonitorSettings, SimObstaclesSettings)


@pytest.mark.parametrize('cls', ALL)
def test_every_field_has_its_default_in_the_yaml_and_none_in_code(cls):
    yaml_defaults = load_defaults(cls.DEFAULTS, near=__file__)
    names = {f.name for f in dataclasses.fields(cls)}
    assert names == set(yaml_defaults), names ^ set(yaml_defaults)
    assert all(f.default is dataclasses.MISSING for f in dataclasses.fields(cls))
    cls.from_dict({})


def test_yaml_values_are_the_running_defaults():
    settings = MpcDcbfSettings.from_dict({})
    # was 0.5 in code and 0.15 in the YAML: the YAML is the one source
    assert settings.odometry_timeout_s == pytest.approx(0.15)
    assert settings.max_yaw_std_rad == pytest.approx(0.1745)
    assert settings.obstacles_grace_s == pytest.approx(1.0)
    assert SimObstaclesSettings.from_dict({}).rate_hz == pytest.approx(20.0)
    assert MissionMonitorSettings.from_dict({}).settle_s == pytest.approx(0.5)


def test_bad_values_name_parameter_value_and_range():
    with pytest.raises(ParameterError) as error:
        MpcDcbfSettings.from_dict({'odometry_timeout_s': 0.0}, namespace='/mpc_dcbf/')
    assert str(error.value) == ('parameter /mpc_dcbf/odometry_timeout_s = 0.0 is invalid: '
                                'accepted a finite number in (0, 10] s')
    with pytest.raises(ParameterError, match='settle_s = -1.0 is invalid'):
        MissionMonitorSettings.from_dict({'settle_s': -1.0})
    with pytest.raises(ParameterError, match='frame_id'):
        SimObstaclesSettings.from_dict({'frame_id': ''})
    with pytest.raises(ParameterError, match='prediction_marker_every = 0'):
        MpcDcbfSettings.from_dict({'prediction_marker_every': 0})


def test_unknown_keys_are_rejected_but_library_keys_pass():
    with pytest.raises(ParameterError, match='odometry_timeout = 0.2 is invalid: accepted no '
                                             'such parameter'):
        MpcDcbfSettings.from_dict({'odometry_timeout': 0.2})
    # written into ~ by dynamic_reconfigure and diagnostic_updater
    MpcDcbfSettings.from_dict({'gamma': 0.2, 'q_x': 10.0, 'diagnostic_period': 1.0})
