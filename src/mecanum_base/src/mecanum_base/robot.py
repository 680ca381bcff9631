"""The robot description (ROS-free): footprint, enclosing radius, wheel geometry and wheel limits of
the physical robot, written once in ``config/robot.yaml`` of this package and read by everything
that needs them (STYLE.md item 12): the base's three nodes (``mecanum_base.settings``), the
controller (``mecanum_nav.controller.settings.ControllerSettings``: ``robot_radius`` and the wheel
polytope), through it the planner and the scenarios, the obstacle tracker's reach rule, the RViz
footprint and the reports.

    from mecanum_base.robot import robot_description
    robot = robot_description()          # config/robot.yaml, validated once, cached
    robot.radius_m, robot.geometry()     # metres; the MecanumGeometry of the kinematics

The file is found next to this module's source tree (source checkout, catkin devel space) or else
through rospkg (an installed package). Every key is required and unknown keys are errors; a bad
value raises :class:`RobotDescriptionError`, a ``ParameterError`` (so a node that reads the
description at start-up exits with the stack's parameter exit code), whose message names the file,
the key, the value and what is accepted.
"""
import dataclasses
import functools
import math
from dataclasses import dataclass

import yaml

from mecanum_base.kinematics import MecanumGeometry
from mecanum_common.settings import ParameterError, convert, describe_range, package_file, setting

PACKAGE = 'mecanum_base'
ROBOT_YAML = (PACKAGE, 'config/robot.yaml')
"""(package, path relative to the package) of the shipped robot description."""


class RobotDescriptionError(ParameterError):
    """A robot description key is missing, unknown or out of range; ``str()`` names the file, the
    key, the value and what is accepted."""

    def __init__(self, source, name, value, accepted):
        self.source = source
        self.name = name
        self.value = value
        self.accepted = accepted
        ValueError.__init__(self, 'robot description %s: %s = %r is invalid: accepted %s'
                            % (source, name, value, accepted))


def _positive(unit, doc):
    return setting(unit, doc, low=0.0, low_open=True)


@dataclass(frozen=True)
class RobotDescription:
    """The physical robot, SI units (the unit is the last part of each name)."""

    footprint_length_m: float = _positive('m', 'frame length along base_link x')
    footprint_width_m: float = _positive('m', 'frame width along base_link y')
    radius_m: float = _positive('m', 'radius of the circle around the robot centre that encloses '
                                'the footprint: the robot in every barrier, safety circle, '
                                'planner clearance and reach rule')
    wheel_radius_m: float = _positive('m', 'Mecanum wheel radius r')
    half_wheelbase_m: float = _positive('m', 'lx: robot centre to the front/rear axle')
    half_track_m: float = _positive('m', 'ly: robot centre to the left/right wheel contact line')
    max_wheel_speed_rad_s: float = _positive(
        'rad/s', 'fastest wheel: the base scales all four wheels by one factor above it; the '
        "controller's wheel polytope keeps every wheel within it")
    max_wheel_accel_rad_s2: float = setting(
        'rad/s^2', "wheel acceleration limit of base_node; 0 = off", low=0.0)

    @classmethod
    def fields(cls):
        return dataclasses.fields(cls)

    @classmethod
    def from_dict(cls, data, source='(mapping)'):
        """The description from a mapping holding every key (``source`` names it in errors)."""
        if not isinstance(data, dict):
            raise RobotDescriptionError(source, '(file)', data,
                                        'a mapping of %s' % ', '.join(f.name for f in cls.fields()))
        known = [f.name for f in cls.fields()]
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise RobotDescriptionError(source, unknown[0], data[unknown[0]],
                                        'no such key (known: %s)' % ', '.join(known))
        values = {}
        for f in cls.fields():
            if f.name not in data:
                raise RobotDescriptionError(source, f.name, None, 'a value (required): %s'
                                            % describe_range(f.metadata, 'a finite number'))
            try:
                values[f.name] = convert(f.name, data[f.name], float, f.metadata)
            except ParameterError as error:
                raise RobotDescriptionError(source, f.name, data[f.name], error.accepted) \
                    from None
        return cls(**values).check(source)

    def check(self, source='(mapping)'):
        """Cross-key rules: the circle encloses the footprint and the wheels sit inside it.
        Returns self."""
        if self.radius_m < self.footprint_half_diagonal_m - 1e-9:
            raise RobotDescriptionError(
                source, 'radius_m', self.radius_m, 'at least the half diagonal of the %g x %g m '
                'footprint, %.4f m (the circle must enclose the robot)'
                % (self.footprint_length_m, self.footprint_width_m, self.footprint_half_diagonal_m))
        if 2.0 * self.half_wheelbase_m > self.footprint_length_m + 1e-9:
            raise RobotDescriptionError(source, 'half_wheelbase_m', self.half_wheelbase_m,
                                        'at most half the footprint length, %g m'
                                        % (0.5 * self.footprint_length_m))
        if 2.0 * self.half_track_m > self.footprint_width_m + 1e-9:
            raise RobotDescriptionError(source, 'half_track_m', self.half_track_m,
                                        'at most half the footprint width, %g m'
                                        % (0.5 * self.footprint_width_m))
        return self

    @property
    def footprint_half_diagonal_m(self) -> float:
        """Half the footprint's diagonal, the smallest enclosing radius [m]."""
        return 0.5 * math.hypot(self.footprint_length_m, self.footprint_width_m)

    @property
    def wheel_lever_m(self) -> float:
        """lx + ly: how much omega adds to a wheel's rim speed [m]."""
        return self.half_wheelbase_m + self.half_track_m

    @property
    def rim_speed_limit_m_s(self) -> float:
        """wheel_radius_m * max_wheel_speed_rad_s: fastest rim speed of a wheel [m/s]."""
        return self.wheel_radius_m * self.max_wheel_speed_rad_s

    def geometry(self) -> MecanumGeometry:
        """The kinematic geometry (identity motor polarity; motor_driver sets its own)."""
        return MecanumGeometry(self.wheel_radius_m, self.half_wheelbase_m, self.half_track_m,
                               self.max_wheel_speed_rad_s, self.max_wheel_accel_rad_s2)

    def base_parameters(self) -> dict:
        """The base nodes' geometry parameters (``mecanum_base.settings.GeometrySettings``
        names, which are this description's own names for them)."""
        return {name: getattr(self, name) for name in BASE_PARAMETERS}


BASE_PARAMETERS = ('wheel_radius_m', 'half_wheelbase_m', 'half_track_m', 'max_wheel_speed_rad_s',
                   'max_wheel_accel_rad_s2')
"""The keys of the description the base nodes take as parameters (same names)."""


def robot_description_path() -> str:
    """Path of the shipped ``config/robot.yaml`` (source tree or installed package)."""
    return package_file(*ROBOT_YAML, near=__file__)


def load_robot_description(path) -> RobotDescription:
    """The description in the YAML file ``path``; raises RobotDescriptionError."""
    try:
        with open(path) as stream:
            data = yaml.safe_load(stream)
    except (OSError, yaml.YAMLError) as error:
        raise RobotDescriptionError(path, '(file)', path, 'a readable YAML file (%s)' % error) \
            from None
    return RobotDescription.from_dict(data, source=path)


@functools.lru_cache(maxsize=None)
def robot_description() -> RobotDescription:
    """The robot description of this workspace (``config/robot.yaml``), read once."""
    return load_robot_description(robot_description_path())


__all__ = ['RobotDescription', 'RobotDescriptionError', 'robot_description',
           'robot_description_path', 'load_robot_description', 'ROBOT_YAML', 'BASE_PARAMETERS']
