"""One robot description (ARCHITECTURE.md, STYLE.md item 12): the robot's radius, footprint, wheel
geometry and wheel limits are written in mecanum_base/config/robot.yaml only, and the base, the
controller (and through it the planner and the scenarios), the obstacle tracker, the markers and
the reports read the same values from it.

The "written once" half reads the shipped files, not the tests: every config, scenario and
campaign YAML, every launch file, and every Python module, node, script and .cfg of the packages.
A YAML or launch file may not set a key that names a robot property (the description's own keys
and the names its readers give them); a Python file may not give such a name a literal number;
and the description's distinctive numbers (radius, half wheelbase, half track) may not appear as
a YAML value or a Python number at all (comments and docstrings may quote them).
"""
import ast
import glob
import io
import math
import os
import tokenize
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest
import yaml

from mecanum_base.kinematics import wheel_speed_matrix, wheel_speed_limits_rows
from mecanum_base.robot import RobotDescription, robot_description, robot_description_path
from mecanum_base.settings import NODE_SETTINGS, BaseNodeSettings
from mecanum_nav import markers
from mecanum_nav.controller.settings import LIMIT_MARGIN, ControllerSettings
from mecanum_nav.obstacle_tracker import ObstacleTrackerSettings, TrackerConfig
from mecanum_nav.runlog import RunLogRecorder
from mecanum_nav.planning.layer import PathLayer
from mecanum_nav.planning.settings import PathLayerSettings
from mecanum_nav.scenario import load_scenario, shipped_scenarios

WS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DESCRIPTION = os.path.join(WS, 'src', 'mecanum_base', 'config', 'robot.yaml')
ROBOT = robot_description()

# ControllerSettings field -> robot description key (the controller's names for them).
CONTROLLER_NAMES = {'robot_radius': 'radius_m', 'wheel_radius': 'wheel_radius_m',
                    'half_wheelbase': 'half_wheelbase_m', 'half_track': 'half_track_m',
                    'max_wheel_speed': 'max_wheel_speed_rad_s',
                    'max_wheel_accel': 'max_wheel_accel_rad_s2'}
# Every name under which a robot property could be written again (the description's bare
# radius_m is also any obstacle's radius: its readers call it robot_radius[_m]).
ROBOT_NAMES = ({f.name for f in RobotDescription.fields()} - {'radius_m'} | set(CONTROLLER_NAMES)
               | {'robot_radius_m', 'footprint_length', 'footprint_width', 'robot_length_m',
                  'robot_width_m'})
# Numbers specific enough that any occurrence is a copy of the description.
DISTINCTIVE = (ROBOT.radius_m, ROBOT.half_wheelbase_m, ROBOT.half_track_m)


def _shipped(patterns):
    found = set()
    for pattern in patterns:
        found.update(glob.glob(os.path.join(WS, pattern), recursive=True))
    return sorted(p for p in found if '__pycache__' not in p
                  and os.path.abspath(p) != os.path.abspath(DESCRIPTION))


YAML_FILES = _shipped(['src/*/config/*.yaml', 'src/*/scenarios/*.yaml',
                       'src/*/campaigns/*.yaml', 'launch/*.yaml'])
LAUNCH_FILES = _shipped(['launch/*.launch', 'src/*/launch/*.launch'])
PYTHON_FILES = _shipped(['src/*/src/**/*.py', 'src/*/nodes/*', 'src/*/scripts/*', 'src/*/cfg/*.cfg',
                         'src/*/setup.py'])


def _is_distinctive(value):
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and any(math.isclose(value, d, rel_tol=0.0, abs_tol=1e-12) for d in DISTINCTIVE))


def _yaml_problems(data, where):
    if isinstance(data, dict):
        for key, value in data.items():
            path = '%s.%s' % (where, key) if where else str(key)
            if key in ROBOT_NAMES:
                yield '%s sets %s = %r' % (path, key, value)
            yield from _yaml_problems(value, path)
    elif isinstance(data, list):
        for i, value in enumerate(data):
            yield from _yaml_problems(value, '%s[%d]' % (where, i))
    elif _is_distinctive(data):
        yield '%s = %r' % (where, data)


def _python_problems(path):
    with open(path) as stream:
        source = stream.read()
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.NUMBER and _is_distinctive(ast.literal_eval(token.string)):
            yield 'line %d: the number %s' % (token.start[0], token.string)
    tree = ast.parse(source, path)

    def literal(node):
        return isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
            and not isinstance(node.value, bool)

    for node in ast.walk(tree):
        targets, value = [], None
        if isinstance(node, ast.Assign):
            targets, value = node.targets, node.value
        elif isinstance(node, ast.AnnAssign):
            targets, value = [node.target], node.value
        elif isinstance(node, ast.keyword):
            if node.arg in ROBOT_NAMES and literal(node.value):
                yield 'line %d: %s=%r' % (node.value.lineno, node.arg, node.value.value)
            continue
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            arguments = node.args.args + node.args.kwonlyargs
            defaults = ([None] * (len(node.args.args) - len(node.args.defaults))
                        + list(node.args.defaults) + list(node.args.kw_defaults))
            for argument, default in zip(arguments, defaults):
                if default is not None and argument.arg in ROBOT_NAMES and literal(default):
                    yield 'line %d: default %s=%r' % (default.lineno, argument.arg, default.value)
            continue
        for target in targets:
            name = getattr(target, 'id', None) or getattr(target, 'attr', None)
            if name and name.lower() in ROBOT_NAMES and value is not None and literal(value):
                yield 'line %d: %s = %r' % (node.lineno, name, value.value)


def _launch_problems(path):
    for element in ElementTree.parse(path).iter():
        name = element.get('name')
        if element.tag in ('param', 'arg') and name in ROBOT_NAMES:
            yield '<%s name="%s">' % (element.tag, name)
        for attribute, text in element.attrib.items():
            try:
                number = float(text)
            except ValueError:
                continue
            if _is_distinctive(number):
                yield '<%s %s="%s">' % (element.tag, attribute, text)
        if element.tag == 'rosparam' and element.text and element.text.strip():
            try:
                data = yaml.safe_load(element.text)
            except yaml.YAMLError:
                continue
            for problem in _yaml_problems(data, ''):
                yield '<rosparam> ' + problem


def test_the_scan_covers_the_shipped_files():
    relative = {os.path.relpath(p, WS) for p in YAML_FILES + LAUNCH_FILES + PYTHON_FILES}
    for expected in ('src/mecanum_base/config/base.yaml', 'src/mecanum_nav/config/controller.yaml',
                     'src/mecanum_nav/config/obstacle_tracker.yaml',
                     'src/mecanum_nav/scenarios/square_static.yaml', 'launch/navigation.launch',
                     'src/mecanum_nav/src/mecanum_nav/controller/settings.py',
                     'src/mecanum_nav/src/mecanum_nav/markers.py', 'src/mecanum_nav/cfg/MpcDcbf.cfg'):
        assert expected in relative, expected
    assert not any(p.startswith(('test/', 'build/', 'devel/')) or '/test/' in p for p in relative)


def test_the_checks_see_a_copy():
    assert list(_yaml_problems({'controller': {'robot_radius': 0.3}}, ''))
    assert list(_yaml_problems({'obstacles': [{'radius': ROBOT.radius_m}]}, ''))
    assert not list(_yaml_problems({'radius': 0.1, 'duration': 20.0}, ''))


def test_the_python_check_sees_a_copy(tmp_path):
    bad = tmp_path / 'bad.py'
    bad.write_text('WHEEL_RADIUS = 0.04\nclass A:\n    half_track: float = 1.0\n'
                   'def f(robot_radius=0.3):\n    g(max_wheel_speed=20.0)\n'
                   'INFLATION = %r + 0.03\n' % ROBOT.radius_m)
    assert len(list(_python_problems(str(bad)))) == 5
    good = tmp_path / 'good.py'
    good.write_text('"""radius 0.235 m in a docstring"""\nx = 0.04  # wheel_radius 0.04\n')
    assert list(_python_problems(str(good))) == []


@pytest.mark.parametrize('path', YAML_FILES, ids=lambda p: os.path.relpath(p, WS))
def test_no_shipped_yaml_repeats_the_description(path):
    with open(path) as stream:
        data = yaml.safe_load(stream)
    assert list(_yaml_problems(data, '')) == [], \
        '%s repeats the robot description (%s): remove it' % (path, robot_description_path())


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: os.path.relpath(p, WS))
def test_no_launch_file_repeats_the_description(path):
    assert list(_launch_problems(path)) == []


@pytest.mark.parametrize('path', PYTHON_FILES, ids=lambda p: os.path.relpath(p, WS))
def test_no_python_file_repeats_the_description(path):
    assert list(_python_problems(path)) == [], \
        '%s repeats the robot description (%s): read it instead' % (path, robot_description_path())


def test_the_description_holds_the_numbers():
    with open(DESCRIPTION) as stream:
        data = yaml.safe_load(stream)
    assert os.path.samefile(robot_description_path(), DESCRIPTION)
    assert RobotDescription.from_dict(data) == ROBOT
    assert all(any(math.isclose(data[key], d) for key in data) for d in DISTINCTIVE)


def test_controller_defaults_are_the_description():
    for settings in (ControllerSettings(), ControllerSettings().validate()):
        for field, key in CONTROLLER_NAMES.items():
            assert getattr(settings, field) == getattr(ROBOT, key), field
    # The controller's limits sit LIMIT_MARGIN (relative) inside the base's: rounding on the way
    # to the base never makes it rescale or ramp a certified command.
    assert ControllerSettings().rim_speed_limit == pytest.approx(
        ROBOT.rim_speed_limit_m_s * (1.0 - LIMIT_MARGIN), rel=1e-12)
    if ROBOT.max_wheel_accel_rad_s2 > 0.0:
        assert ControllerSettings().wheel_rate_limit == pytest.approx(
            ROBOT.wheel_radius_m * ROBOT.max_wheel_accel_rad_s2
            / BaseNodeSettings.defaults()['rate_hz'] * (1.0 - LIMIT_MARGIN), rel=1e-12)
    else:   # shipped: no acceleration limit, so no rate rows either
        assert ControllerSettings().wheel_rate_limit == math.inf
        assert not ControllerSettings().uses_wheel_rate_limit
    assert ControllerSettings().wheel_lever == pytest.approx(ROBOT.wheel_lever_m)
    # an explicit value still overrides, for the controller only
    assert ControllerSettings.from_dict({'robot_radius': 0.3}).robot_radius == 0.3
    assert robot_description().radius_m == ROBOT.radius_m


def test_controller_polytope_is_the_base_saturation_limit():
    settings = ControllerSettings().validate()
    geometry = ROBOT.geometry()
    np.testing.assert_allclose(settings.wheel_rows() / geometry.wheel_radius_m,
                               wheel_speed_matrix(geometry))
    rows, bounds = wheel_speed_limits_rows(geometry)
    np.testing.assert_allclose(bounds * geometry.wheel_radius_m * (1.0 - LIMIT_MARGIN),
                               np.full(8, settings.rim_speed_limit), rtol=1e-12)
    assert np.all(settings.rim_speed_limit < bounds * geometry.wheel_radius_m)


def test_shipped_controller_yaml_and_scenarios_use_the_description():
    with open(os.path.join(WS, 'src', 'mecanum_nav', 'config', 'controller.yaml')) as stream:
        settings = ControllerSettings.from_dict(yaml.safe_load(stream))
    scenarios = [load_scenario(name).controller for name in shipped_scenarios()]
    assert len(scenarios) >= 6
    for s in [settings] + scenarios:
        for field, key in CONTROLLER_NAMES.items():
            assert getattr(s, field) == getattr(ROBOT, key), field


def test_base_nodes_read_the_description():
    for node, cls in NODE_SETTINGS.items():
        geometry = cls.from_dict({}).geometry()
        for key in ('wheel_radius_m', 'half_wheelbase_m', 'half_track_m',
                    'max_wheel_speed_rad_s', 'max_wheel_accel_rad_s2'):
            assert getattr(geometry, key) == getattr(ROBOT, key), (node, key)


def test_tracker_planner_markers_and_reports_read_the_description():
    assert ObstacleTrackerSettings.from_dict({}).tracker_config().robot_radius_m == ROBOT.radius_m
    assert TrackerConfig().robot_radius_m == ROBOT.radius_m
    layer = PathLayer.for_controller(PathLayerSettings.from_dict({'enabled': True}),
                                     ControllerSettings().validate())
    assert layer.planner.robot_radius == ROBOT.radius_m
    points = np.array(markers.footprint_points(0.0, 0.0, 0.0))
    assert np.ptp(points[:, 0]) == pytest.approx(ROBOT.footprint_length_m)
    assert np.ptp(points[:, 1]) == pytest.approx(ROBOT.footprint_width_m)
    assert RunLogRecorder().meta['robot_radius'] == ROBOT.radius_m
