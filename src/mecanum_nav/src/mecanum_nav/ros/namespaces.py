"""Where a robot's topics are: the single robot's at the root (``/cmd_vel``), a fleet robot's in
its namespace, its name (``/robot0/cmd_vel``; README "Fleet in the graph")."""


def robot_topic(robot, topic):
    """The global name of ``topic`` (relative, e.g. ``robot/odometry``) of robot ``robot``
    ('' = the single robot)."""
    return '/%s/%s' % (robot, topic) if robot else '/' + topic


def robot_names(scenario):
    """The robots' names of a scenario: each fleet robot's, or [''] for the single robot."""
    return [r.name for r in scenario.robots] if scenario.is_fleet else ['']


__all__ = ['robot_topic', 'robot_names']
