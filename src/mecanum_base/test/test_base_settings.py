"""Unit tests of the mecanum_base node settings: defaults from the YAML files and the robot
description, ranges, unknown keys, and the shared base.yaml loaded into nodes that use only part
of it."""
import math
import os

import pytest
import yaml

from mecanum_base.kinematics import inverse_kinematics, saturate
from mecanum_base.robot import BASE_PARAMETERS, robot_description
from mecanum_base.settings import (BaseNodeSettings, GeometrySettings, MotorDriverSettings,
                                   NODE_SETTINGS, SimBaseSettings)
from mecanum_common.settings import NodeSettings, ParameterError

CONFIG = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'config')


def _yaml(name):
    with open(os.path.join(CONFIG, name)) as stream:
        return yaml.safe_load(stream)


@pytest.mark.parametrize('cls, files', [
    (BaseNodeSettings, ['base.yaml']),
    (SimBaseSettings, ['base.yaml', 'sim_base.yaml']),
    (MotorDriverSettings, ['base.yaml', 'motor_driver.yaml'])])
def test_every_field_has_its_default_in_the_yaml_and_nothing_else(cls, files):
    # The geometry comes from the robot description (config/robot.yaml), the rest from the
    # node's YAML files, which repeat none of the description's keys.
    robot = _yaml('robot.yaml')
    merged = {name: robot[name] for name in BASE_PARAMETERS}
    for name in files:
        own = _yaml(name)
        assert not set(own) & set(robot), '%s repeats the robot description' % name
        merged.update(own)
    settings = cls.from_dict({})
    fields = {f.name for f in cls.fields()}
    assert fields <= set(merged), 'fields without a YAML default: %s' % (fields - set(merged))
    for name in fields:
        assert getattr(settings, name) == merged[name], name
    # Whatever the YAML files hold beyond the fields is base_node's part of base.yaml.
    assert set(merged) - fields <= set(cls.IGNORED_KEYS)


def test_a_node_yaml_repeating_the_geometry_is_refused(monkeypatch):
    monkeypatch.setattr(NodeSettings, 'defaults',
                        classmethod(lambda cls: {'rate_hz': 50.0, 'wheel_radius_m': 0.05}))
    with pytest.raises(ParameterError, match='wheel_radius_m = 0.05 is invalid: accepted no '
                                             'default in config/base.yaml: the robot '
                                             'description config/robot.yaml owns it'):
        BaseNodeSettings.from_dict({})


def test_geometry_is_the_robot_description_of_the_paper_platform():
    geometry = BaseNodeSettings.from_dict({}).geometry()
    assert geometry == robot_description().geometry()
    # The paper's v_max = 0.26 m/s with omega_max = 1.8 rad/s is reachable without saturation.
    _, factor = saturate(inverse_kinematics(geometry, 0.26, 0.0, 1.8),
                         geometry.max_wheel_speed_rad_s)
    assert factor == 1.0
    assert geometry.wheel_directions == (1, 1, 1, 1)


@pytest.mark.parametrize('cls, name, value, accepted', [
    (BaseNodeSettings, 'wheel_radius_m', -0.1, 'a finite number in (0, inf) m'),
    (BaseNodeSettings, 'cmd_vel_timeout', 0.0, 'a finite number in (0, 10] s'),
    (BaseNodeSettings, 'odom_frame', ' ', 'a non-empty frame name'),
    (BaseNodeSettings, 'max_wheel_accel_rad_s2', -1.0, 'a finite number in [0, inf) rad/s^2'),
    (BaseNodeSettings, 'yaw_variance_per_rad', -1.0, 'in [0, inf)'),
    (SimBaseSettings, 'speed', 0.0, 'a finite number in [0.01, 100]'),
    (SimBaseSettings, 'half_track_m', 'wide', 'a finite number in (0, inf) m'),
    (SimBaseSettings, 'seed', 1.5, 'an integer in [0, inf)'),
    (SimBaseSettings, 'time_constant_s', math.nan, 'a finite number in [0, 10] s'),
    (SimBaseSettings, 'publish_rate_hz', 200.0, '[1, physics_rate_hz = 100] Hz'),
    (MotorDriverSettings, 'wheel_directions', [1, 2, 1, 1], 'each +1 or -1'),
    (MotorDriverSettings, 'wheel_directions', [1, -1, 1], 'each +1 or -1'),
    (MotorDriverSettings, 'wheel_directions', [True, 1, 1, 1], 'each +1 or -1'),
    (MotorDriverSettings, 'encoder_ticks_per_rev', 0, 'a finite number in (0, inf) ticks/rev'),
    (MotorDriverSettings, 'baud', 9600.5, 'an integer in [1200, 4e+06] Bd'),
])
def test_bad_values_name_parameter_value_and_range(cls, name, value, accepted):
    with pytest.raises(ParameterError) as info:
        cls.from_dict({name: value}, namespace='/node/')
    text = str(info.value)
    assert text.startswith('parameter /node/%s = %r is invalid: accepted ' % (name, value))
    assert accepted in text


def test_base_node_keys_are_ignored_by_the_others_but_typos_are_not():
    base_only = {'rate_hz': 50.0, 'cmd_vel_timeout': 0.25, 'publish_tf': True,
                 'odom_frame': 'odom', 'position_variance_per_m': 1e-4}
    assert SimBaseSettings.from_dict(base_only).speed == 1.0
    assert MotorDriverSettings.from_dict(base_only).baud == 115200
    # sim_base has its own base_frame: it is read, not ignored.
    assert SimBaseSettings.from_dict({'base_frame': 'robot'}).base_frame == 'robot'
    for cls in (BaseNodeSettings, SimBaseSettings, MotorDriverSettings):
        with pytest.raises(ParameterError, match='no such parameter'):
            cls.from_dict({'wheel_radius': 0.04})
    with pytest.raises(ParameterError, match='no such parameter'):
        BaseNodeSettings.from_dict({'speed': 1.0})


def test_settings_build_the_library_objects():
    driver = MotorDriverSettings.from_dict({'wheel_directions': [1, -1, 1, -1]})
    assert driver.geometry().wheel_directions == (1, -1, 1, -1)
    assert driver.geometry().wheel_radius_m == 0.04
    sim = SimBaseSettings.from_dict({'max_wheel_speed_rad_s': 12.0, 'seed': 3})
    assert (sim.wheel_sim().max_wheel_speed_rad_s, sim.wheel_sim().seed) == (12.0, 3)
    noise = BaseNodeSettings.from_dict({'yaw_variance_per_m': 0.5}).noise()
    assert noise.yaw_variance_per_m == 0.5 and noise.position_variance_per_m == 1e-4


def test_node_table_and_shared_geometry():
    assert set(NODE_SETTINGS) == {'base_node', 'sim_base', 'motor_driver'}
    geometry_fields = {f.name for f in GeometrySettings.fields()}
    for cls in NODE_SETTINGS.values():
        assert geometry_fields <= {f.name for f in cls.fields()}
        assert 'diagnostic_period' in cls.IGNORED_KEYS
        for f in cls.fields():
            assert f.metadata['doc'], f.name   # every parameter documented
