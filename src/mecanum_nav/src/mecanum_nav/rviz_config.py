"""The RViz configuration of a fleet (issue 20): the single-robot configuration
(``rviz/mecanum_nav.rviz``) with its per-robot displays repeated for every robot of the fleet,
on that robot's namespaced topics, so RViz shows all robots with their plans.

Per robot (``PER_ROBOT_TOPICS``): the controller's markers (arena, footprint, safety circles,
candidates, status), its reference and predicted path (the plan), its pose estimate, its
tracker's obstacle markers and hedgehog tracks, its ground truth. Once for the arena: the grid
and the simulator's ground-truth obstacles. Each robot's displays are named ``NAME: <display>``,
its two paths get a colour of its own (``ROBOT_COLOURS``, in turn), and only the first robot's
tracker displays are enabled (every robot's tracker sees the same obstacles; tick the others on
in RViz). The toolbar gets a "2D Nav Goal" per robot, publishing on ``/NAME/move_base_simple/goal``.

Plain data (YAML in, YAML out): fleet_launcher writes the result next to the robots' scenario views
and starts RViz with it (sim.launch ``fleet:=true rviz:=true``)."""
import copy
import os

import yaml

PER_ROBOT_TOPICS = ('/mpc_dcbf/markers', '/mpc_dcbf/reference_path', '/mpc_dcbf/predicted_path',
                    '/robot/pose', '/obstacle_tracker/markers', '/hedgehogs/odometry',
                    '/sim/ground_truth')
"""Topics of the single-robot configuration that are a robot's own (relative in its namespace)."""
FIRST_ROBOT_ONLY = ('/obstacle_tracker/markers', '/hedgehogs/odometry')
"""Per-robot displays enabled for the first robot only (the others start unticked)."""
ROBOT_COLOURS = ('25; 255; 0', '0; 170; 255', '255; 170; 0', '255; 0; 255', '0; 255; 255',
                 '255; 255; 0')
"""RViz colours (R; G; B) of the robots' paths, in turn."""
GOAL_TOOL = 'rviz/SetGoal'


def _topic_key(display):
    return 'Marker Topic' if 'Marker Topic' in display else 'Topic' if 'Topic' in display \
        else None


def fleet_rviz_config(template_text, robots):
    """The fleet configuration (YAML text) from the single-robot one (``template_text``) and the
    robots' names (namespaces, in order). ValueError for no robots, a repeated or empty name, or a
    template without 'Visualization Manager' displays."""
    robots = [str(name) for name in robots]
    if not robots:
        raise ValueError('robots: expected at least one robot name, got none')
    if any(not name or '/' in name for name in robots) or len(set(robots)) != len(robots):
        raise ValueError('robots: expected distinct names without "/", got %r' % (robots,))
    config = yaml.safe_load(template_text)
    try:
        manager = config['Visualization Manager']
        displays = manager['Displays']
    except (KeyError, TypeError):
        raise ValueError('template: no "Visualization Manager" displays (not an RViz '
                         'configuration)')
    shared, own = [], []
    for display in displays:
        key = _topic_key(display)
        (own if key and display[key] in PER_ROBOT_TOPICS else shared).append(display)
    out = list(shared)
    for index, name in enumerate(robots):
        colour = ROBOT_COLOURS[index % len(ROBOT_COLOURS)]
        for display in own:
            copied = copy.deepcopy(display)
            key = _topic_key(copied)
            topic = copied[key]
            copied[key] = '/%s%s' % (name, topic)
            copied['Name'] = '%s: %s' % (name, display.get('Name', topic))
            if copied.get('Class') == 'rviz/Path':
                copied['Color'] = colour
            if index and topic in FIRST_ROBOT_ONLY:
                copied['Enabled'] = False
            out.append(copied)
    manager['Displays'] = out
    tools = [t for t in manager.get('Tools', []) if t.get('Class') != GOAL_TOOL]
    position = next((i for i, t in enumerate(manager.get('Tools', []))
                     if t.get('Class') == GOAL_TOOL), len(tools))
    goals = [{'Class': GOAL_TOOL, 'Topic': '/%s/move_base_simple/goal' % name}
             for name in robots]
    manager['Tools'] = tools[:position] + goals + tools[position:]
    return yaml.safe_dump(config, default_flow_style=False, sort_keys=False)



def write_fleet_rviz_config(template_path, out_path, robots):
    """Write the fleet configuration of ``robots`` built from the file ``template_path`` to
    ``out_path`` (its folder created if missing); returns out_path."""
    with open(template_path) as f:
        text = fleet_rviz_config(f.read(), robots)
    folder = os.path.dirname(os.path.abspath(out_path))
    os.makedirs(folder, exist_ok=True)
    with open(out_path, 'w') as f:
        f.write(text)
    return out_path


def main(argv=None):
    """``python3 -m mecanum_nav.rviz_config TEMPLATE OUT NAME [NAME ...]``: write the fleet
    configuration of the robots NAME... to OUT and print OUT (a launch file's
    ``<param command=...>`` takes the path from it)."""
    import argparse
    import sys
    parser = argparse.ArgumentParser(prog='python3 -m mecanum_nav.rviz_config',
                                     description=main.__doc__.split('\n')[0])
    parser.add_argument('template', help='the single-robot RViz configuration')
    parser.add_argument('out', help='where to write the fleet configuration')
    parser.add_argument('robots', nargs='+', help='robot names (namespaces)')
    args = parser.parse_args(argv)
    sys.stdout.write(write_fleet_rviz_config(args.template, args.out, args.robots))   # no newline: a launch file's <param command=...> takes it whole


__all__ = ['FIRST_ROBOT_ONLY', 'PER_ROBOT_TOPICS', 'ROBOT_COLOURS', 'fleet_rviz_config', 'main',
           'write_fleet_rviz_config']


if __name__ == '__main__':
    main()
