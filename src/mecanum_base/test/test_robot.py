"""Unit tests of the robot description (mecanum_base.robot): the shipped file, where it is found,
and errors that name the file, the key, the value and what is accepted."""
import os

import pytest
import rospkg
import yaml

from mecanum_base.kinematics import MecanumGeometry
from mecanum_base.robot import (BASE_PARAMETERS, ROBOT_YAML, RobotDescription,
                                RobotDescriptionError, load_robot_description, robot_description,
                                robot_description_path)
from mecanum_common.settings import ParameterError

HERE = os.path.dirname(os.path.abspath(__file__))
SHIPPED = os.path.join(HERE, '..', 'config', 'robot.yaml')


def _shipped():
    with open(SHIPPED) as stream:
        return yaml.safe_load(stream)


def test_the_shipped_description_is_found_in_the_source_tree_and_through_rospkg():
    assert os.path.samefile(robot_description_path(), SHIPPED)
    # installed / devel space: the same file through the package path
    installed = os.path.join(rospkg.RosPack().get_path(ROBOT_YAML[0]), ROBOT_YAML[1])
    assert os.path.samefile(installed, SHIPPED)
    assert load_robot_description(installed) == robot_description()


def test_the_shipped_description_is_the_paper_platform():
    robot = robot_description()
    assert robot is robot_description()                 # read once
    assert robot == RobotDescription.from_dict(_shipped())
    # the circle encloses the 340 x 320 mm frame, and the wheels sit inside it
    assert robot.footprint_half_diagonal_m <= robot.radius_m < robot.footprint_half_diagonal_m + 0.005
    assert 2 * robot.half_wheelbase_m < robot.footprint_length_m
    assert 2 * robot.half_track_m < robot.footprint_width_m
    assert robot.rim_speed_limit_m_s == pytest.approx(robot.wheel_radius_m
                                                      * robot.max_wheel_speed_rad_s)
    assert robot.wheel_lever_m == pytest.approx(robot.half_wheelbase_m + robot.half_track_m)


def test_geometry_and_base_parameters_carry_the_same_numbers():
    robot = robot_description()
    geometry = robot.geometry()
    assert isinstance(geometry, MecanumGeometry) and geometry.wheel_directions == (1, 1, 1, 1)
    assert robot.base_parameters() == {name: getattr(geometry, name) for name in BASE_PARAMETERS}


@pytest.mark.parametrize('key, value, accepted', [
    ('radius_m', -0.1, 'a finite number in (0, inf) m'),
    ('wheel_radius_m', 'big', 'a finite number in (0, inf) m'),
    ('max_wheel_speed_rad_s', float('nan'), 'a finite number in (0, inf) rad/s'),
    ('max_wheel_accel_rad_s2', -1.0, 'a finite number in [0, inf) rad/s^2'),
    ('half_track_m', True, 'a finite number'),
    ('radius_m', 0.2, 'at least the half diagonal of the 0.34 x 0.32 m footprint, 0.2335 m'),
    ('half_wheelbase_m', 0.2, 'at most half the footprint length, 0.17 m'),
    ('half_track_m', 0.17, 'at most half the footprint width, 0.16 m'),
])
def test_a_bad_value_names_the_file_key_value_and_range(key, value, accepted):
    data = dict(_shipped(), **{key: value})
    with pytest.raises(RobotDescriptionError) as info:
        RobotDescription.from_dict(data, source='/some/robot.yaml')
    text = str(info.value)
    assert text.startswith('robot description /some/robot.yaml: %s = %r is invalid: accepted '
                           % (key, value)), text
    assert accepted in text
    assert info.value.name == key
    assert isinstance(info.value, ParameterError)       # a node exits with the parameter code


def test_missing_and_unknown_keys_are_errors():
    data = _shipped()
    del data['half_track_m']
    with pytest.raises(RobotDescriptionError, match='half_track_m = None is invalid: accepted a '
                                                    r'value \(required\)'):
        RobotDescription.from_dict(data)
    with pytest.raises(RobotDescriptionError, match="wheel_radius = 0.04 is invalid: accepted no "
                                                    "such key"):
        RobotDescription.from_dict(dict(_shipped(), wheel_radius=0.04))
    with pytest.raises(RobotDescriptionError, match='accepted a mapping of footprint_length_m'):
        RobotDescription.from_dict([1, 2])


def test_an_unreadable_file_is_named(tmp_path):
    missing = str(tmp_path / 'robot.yaml')
    with pytest.raises(RobotDescriptionError, match='robot description %s: .*a readable YAML'
                                                    % missing):
        load_robot_description(missing)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('radius_m: [0.2\n')
    with pytest.raises(RobotDescriptionError, match='a readable YAML file'):
        load_robot_description(str(bad))


def test_the_description_is_immutable():
    with pytest.raises(AttributeError):
        robot_description().radius_m = 0.3
