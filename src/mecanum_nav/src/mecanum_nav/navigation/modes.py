"""Typed modes, reasons and safety levels of the navigator (never a string to match).

``Mode`` values equal the ``mecanum_nav/ControllerStatus`` MODE_* constants, so the node copies
them into the message unchanged. Every ``Reason`` says how the step is commanded (``Action``: the
controller tracks, the controller holds a set-point with the barrier active, a heading-acquisition
move, or zero without the controller) and the diagnostics level it carries.
"""
import enum


class Mode(enum.IntEnum):
    """What the robot is doing (ControllerStatus.mode)."""
    IDLE = 0
    SETPOINT = 1
    TRAJECTORY = 2
    GOAL_REACHED = 3
    STOPPED = 4
    STALLED = 5

    @property
    def label(self):
        return self.name.lower().replace('_', ' ')


class Level(enum.IntEnum):
    """Diagnostics level (the values of diagnostic_msgs/DiagnosticStatus)."""
    OK = 0
    WARN = 1
    ERROR = 2


class Action(enum.Enum):
    TRACK = 'track'          # the controller tracks the reference
    HOLD = 'hold'            # the controller holds a set-point, barrier active
    ACQUIRE = 'acquire'      # a heading-acquisition move (heading_acquisition checked its disc)
    STOP = 'stop'            # zero command without the controller (unknown pose, operator)


class Reason(enum.Enum):
    """Why a step is not plain tracking (``NONE`` when it is)."""
    # (action, level, text) ; text is the start of the status text, details follow
    NONE = (Action.TRACK, Level.OK, '')
    NO_POSE = (Action.STOP, Level.WARN, 'no /robot/odometry received yet')
    POSE_STALE = (Action.STOP, Level.ERROR, "Haven't received /robot/odometry")
    OPERATOR_STOP = (Action.STOP, Level.WARN, 'operator stop')
    # Only an unknown pose and the operator stop command zero without the barrier; every other
    # stop holds the current estimate through the controller (issue 18 part 4).
    NO_OBSTACLES = (Action.HOLD, Level.WARN, 'no /obstacles received yet')
    OBSTACLES_LOST = (Action.HOLD, Level.ERROR, "Haven't received /obstacles")
    STEP_FAILED = (Action.HOLD, Level.ERROR, 'control step failed')
    OBSTACLES_STALE = (Action.HOLD, Level.WARN, "Haven't received /obstacles")
    GOAL_REFUSED = (Action.HOLD, Level.WARN, 'goal rejected')
    NO_GOAL = (Action.HOLD, Level.OK, 'no goal')
    GOAL_REACHED = (Action.HOLD, Level.OK, 'goal reached')
    WAITING_FOR_START = (Action.HOLD, Level.OK, 'waiting for /mission/start')
    OBSTACLE_SILENT = (Action.HOLD, Level.WARN, 'obstacle silent')
    OBSTACLES_UNSEEN = (Action.HOLD, Level.WARN, 'obstacle hedgehog never reported')
    HEADING_UNCERTAIN = (Action.HOLD, Level.WARN, 'heading uncertain')
    HEADING_ACQUISITION = (Action.ACQUIRE, Level.WARN, 'heading uncertain')
    STALLED = (Action.TRACK, Level.WARN, 'stalled')
    GOAL_TAKEN = (Action.TRACK, Level.WARN, 'goal taken')

    @property
    def action(self):
        return self.value[0]

    @property
    def level(self):
        return self.value[1]

    @property
    def text(self):
        return self.value[2]

    @property
    def stale_input(self):
        return self in (Reason.POSE_STALE, Reason.OBSTACLES_LOST)


# /diagnostics level of each safety mechanism (StepResult.safety) that acted on a step.
SAFETY_LEVELS = {'none': Level.OK, 'slack-later': Level.OK,
                 'fallback-plan': Level.WARN, 'fallback-stop': Level.WARN, 'unsafe': Level.ERROR}


__all__ = ['Action', 'Level', 'Mode', 'Reason', 'SAFETY_LEVELS']
