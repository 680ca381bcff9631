"""The fleet's RViz configuration (mecanum_nav.rviz_config) built from the shipped single-robot
one: every per-robot display repeated on each robot's namespaced topics, shared ones once, a goal
tool per robot, validation."""
import os
import subprocess
import sys

import pytest
import yaml

from mecanum_nav.rviz_config import PER_ROBOT_TOPICS, fleet_rviz_config

TEMPLATE = os.path.join(os.path.dirname(__file__), '..', '..', '..', 'rviz', 'mecanum_nav.rviz')


def displays(config):
    return config['Visualization Manager']['Displays']


def topic(display):
    return display.get('Marker Topic', display.get('Topic')) or ''


def test_every_robot_gets_its_own_displays_and_goal_tool():
    template = open(TEMPLATE).read()
    single = displays(yaml.safe_load(template))
    own = [d for d in single if topic(d) in PER_ROBOT_TOPICS]
    shared = [d for d in single if topic(d) not in PER_ROBOT_TOPICS]
    assert len(own) == 7 and {d['Class'] for d in shared} >= {'rviz/Grid'}
    config = yaml.safe_load(fleet_rviz_config(template, ['alpha', 'bravo', 'charlie']))
    out = displays(config)
    assert len(out) == len(shared) + 3 * len(own)
    for name in ('alpha', 'bravo', 'charlie'):
        mine = [d for d in out if d['Name'].startswith(name + ': ')]
        assert sorted(topic(d) for d in mine) == sorted('/%s%s' % (name, t)
                                                        for t in PER_ROBOT_TOPICS)
    # the plans (predicted paths) of the robots in different colours
    colours = [d['Color'] for d in out if topic(d).endswith('/mpc_dcbf/predicted_path')]
    assert len(set(colours)) == 3
    # the ground-truth obstacles once, on the global topic; tracker displays on for alpha only
    assert [topic(d) for d in out].count('/sim_obstacles/markers') == 1
    tracker = {d['Name'].split(':')[0]: d['Enabled'] for d in out
               if topic(d).endswith('/obstacle_tracker/markers')}
    assert tracker == {'alpha': True, 'bravo': False, 'charlie': False}
    goals = [t['Topic'] for t in config['Visualization Manager']['Tools']
             if t['Class'] == 'rviz/SetGoal']
    assert goals == ['/%s/move_base_simple/goal' % n for n in ('alpha', 'bravo', 'charlie')]


@pytest.mark.parametrize('robots,message', [
    ([], 'at least one robot'), (['a', 'a'], 'distinct'), (['a/b'], 'distinct'), ([''], 'distinct')])
def test_bad_robot_lists_are_refused(robots, message):
    with pytest.raises(ValueError, match=message):
        fleet_rviz_config(open(TEMPLATE).read(), robots)


def test_a_file_that_is_not_an_rviz_configuration_is_refused():
    with pytest.raises(ValueError, match='Visualization Manager'):
        fleet_rviz_config('a: 1\n', ['a'])


def test_the_command_line_writes_the_file_and_prints_its_path(tmp_path):
    out = tmp_path / 'sub' / 'fleet.rviz'
    done = subprocess.run([sys.executable, '-m', 'mecanum_nav.rviz_config', TEMPLATE, str(out),
                           'r1', 'r2'], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(out)
    assert len(displays(yaml.safe_load(out.read_text()))) == \
        len(displays(yaml.safe_load(open(TEMPLATE)))) + 7
