"""Settings of the mecanum_nav nodes mpc_dcbf, mission_monitor and sim_obstacles (ROS-free).

One dataclass per node on ``mecanum_common.settings.NodeSettings``: every private parameter with its
type, unit and accepted range; the defaults live only in the YAML files named by ``DEFAULTS``
(``config/mpc_dcbf.yaml``, ``config/mission_monitor.yaml``, ``config/sim_obstacles.yaml``). The
nodes read them once with ``mecanum_common.ros.node.read_settings``. The controller's own settings
(Ts, N, gamma, d_safe, weights, limits) are ``controller.settings.ControllerSettings``, not these.
"""
import math
from dataclasses import dataclass
from typing import List

from mecanum_common.settings import NodeSettings, setting
from mecanum_nav.planning.settings import PathLayerSettings

DIAGNOSTIC_KEYS = ('diagnostic_period',)
"""Private parameters that diagnostic_updater itself reads (set by make_updater)."""

# dynamic_reconfigure's server writes its parameters into ~ (see MpcDcbf.cfg): not node settings.
RECONFIGURE_KEYS = ('gamma', 'd_safe', 'v_max', 'omega_max', 'slack_weight', 'q_x', 'q_y',
                    'q_theta', 'qt_x', 'qt_y', 'qt_theta', 'r_v_long', 'r_v_lat', 'r_omega',
                    'groups')


def _non_empty(value):
    return bool(value)


@dataclass
class MpcDcbfSettings(NodeSettings):
    """Private parameters of mpc_dcbf_node (controller settings aside)."""
    DEFAULTS = (('mecanum_nav', 'config/mpc_dcbf.yaml'),)
    IGNORED_KEYS = DIAGNOSTIC_KEYS + RECONFIGURE_KEYS

    scenario: str = setting('', "scenario name or path: its controller settings and reference "
                            "('' = none: goals from /move_base_simple/goal or ~path)")
    controller_config: str = setting('', "YAML file of ControllerSettings fields, used without a "
                                     "scenario ('' = the core's defaults)")
    controller: dict = setting('', 'ControllerSettings fields over controller_config')
    controller_overrides: dict = setting('', 'ControllerSettings fields applied last')
    control_rate_hz: float = setting('Hz', 'timer rate; 0 = 1 / Ts', low=0.0, high=200.0)
    odometry_timeout_s: float = setting('s', 'older /robot/odometry: zero command, ERROR',
                                        low=0.0, high=10.0, low_open=True)
    obstacles_timeout_s: float = setting(
        's', 'older /obstacles: the robot stops tracking and holds its pose (barrier on the last '
        'obstacles, the moving ones grown: stale_growth_speed_m_s)', low=0.0, high=10.0, low_open=True)
    obstacles_grace_s: float = setting(
        's', 'after obstacles_timeout_s, hold this long more, then hold with level ERROR',
        low=0.0, high=10.0)
    require_obstacles: bool = setting('', 'false: run without an obstacle_tracker')
    silent_obstacle_timeout_s: float = setting(
        's', "an obstacle on /obstacles whose last fix is older than this (its hedgehog silent: "
        "the tracker's growing disc) that can reach the robot within the horizon: hold the "
        "pose, 'obstacle silent', until it reports again",
        low=0.0, high=600.0, low_open=True)
    require_every_obstacle_seen: bool = setting(
        '', "true: hold, 'obstacle hedgehog never reported', while /obstacles lists a configured "
        "obstacle hedgehog that has never reported (never_reported); false: drive without it")
    stale_growth_speed_m_s: float = setting(
        'm/s', '/obstacles older than obstacles_timeout_s: each moving obstacle becomes a disc at '
        'its last position whose radius grows by max(this, its own speed) times the age of the '
        'array (a plausible speed: 0.5 m/s, a walking person)', low=0.0, high=5.0)
    stale_growth_max_m: float = setting('m', 'cap of that growth', low=0.0, high=10.0)
    heading_cone_sigmas: float = setting(
        '-', 'heading uncertain (yaw std > max_yaw_std_rad): a translation is commanded only if '
        'it satisfies the one-step barrier for every heading within this many yaw std (plus '
        'the rotation of the step) of the estimate', low=0.0, high=100.0)
    goal_tolerance_m: float = setting('m', 'goal reached within this distance', low=0.0,
                                      high=1.0, low_open=True)
    goal_tolerance_rad: float = setting('rad', 'goal reached within this heading error',
                                        low=0.0, high=math.pi, low_open=True)
    frame_id: str = setting('', 'frame of odometry, obstacles, goals and paths',
                            accepted='a non-empty string', check=_non_empty)
    wait_for_mission_start: bool = setting('', "true: the scenario's reference starts at "
                                           "/mission/start")
    path_speed_m_s: float = setting('m/s', 'speed along a ~path', low=0.0, high=5.0,
                                    low_open=True)
    robot_uncertainty_sigmas: float = setting('-', 'obstacle radius += k * sigma of the robot '
                                              'position (capped)', low=0.0, high=10.0)
    max_robot_inflation_m: float = setting('m', 'cap of that inflation', low=0.0, high=1.0)
    max_yaw_std_rad: float = setting(
        'rad', 'yaw std of /robot/odometry (covariance[35]) above which the robot holds its pose '
        'instead of driving (heading uncertain)', low=0.0, high=2.0 * math.pi, low_open=True)
    heading_acquisition: bool = setting('', 'heading uncertain and a goal to go to: make short '
                                        'straight moves (only while the reachable disc is clear)')
    heading_acquisition_speed_m_s: float = setting('m/s', 'forward speed of a heading-acquisition '
                                                   'move', low=0.0, high=0.5, low_open=True)
    heading_acquisition_distance_m: float = setting('m', 'length of one heading-acquisition move',
                                                    low=0.0, high=2.0, low_open=True)
    heading_acquisition_attempts: int = setting('-', 'moves tried before holding', low=0,
                                                high=10)
    goal_leave_distance_m: float = setting(
        'm', 'after arrival, pushed farther than this from the goal: drive back to it (mode '
        'setpoint again)', low=0.0, high=5.0, low_open=True)
    goal_taken_s: float = setting('s', "an obstacle's safety circle covers the goal this long: "
                                  "mode stalled, reason 'goal taken'", low=0.0, high=600.0)
    stall_timeout_s: float = setting(
        's', 'goals without the path layer: no progress toward the goal this long -> mode '
        'stalled (path-layer goals use path_layer.stall_timeout_s)', low=0.0, high=3600.0,
        low_open=True)
    progress_min_m: float = setting('m', 'less progress toward the goal than this counts as '
                                    'none (the stall watch above)', low=0.0, high=5.0,
                                    low_open=True)
    goal_homotopy_candidates: int = setting('-', 'homotopy_candidates of the controller for goals '
                                            'from /move_base_simple/goal (1 = the paper\'s '
                                            'controller)', low=1, high=8)
    path_layer: dict = setting('', 'path layer for goals from /move_base_simple/goal: keys of '
                               'config/path_layer.yaml (PathLayerSettings) over its defaults')
    publish_markers: bool = setting('', '~markers for RViz')
    marker_rate_hz: float = setting('Hz', '~markers at most this often (a lower rate than the '
                                    'control steps; 0 = every control step)', low=0.0,
                                    high=1000.0)
    prediction_marker_every: int = setting('-', 'draw every k-th predicted obstacle position',
                                           low=1, high=1000)
    dynamic_reconfigure: bool = setting('', 'live tuning server on ~')
    robot_address: int = setting('-', "the robot's hedgehog address in a fleet: its plan goes to "
                                 "/fleet/plan_<address> (0 = not a fleet member: no plan)",
                                 low=0, high=254)
    fleet_addresses: List[int] = setting('-', "the other fleet robots' hedgehog addresses: their "
                                         "plans are read from /fleet/plan_<address>",
                                         low=1, high=254)
    shared_avoidance: bool = setting('', 'fleet robots with fresh plans are predicted by their '
                                     'plans and each takes its share of the barrier; false: '
                                     'the ablation, constant velocity, full responsibility')
    plan_timeout_s: float = setting('s', 'an other robot\'s plan older than this is stale (full '
                                    'responsibility)', low=0.0, high=10.0, low_open=True)
    robot_share: float = setting('-', "the robot's share of a robot-robot barrier (raised to "
                                 "(R_i + d_safe) / (R_i + R_j + d_safe) at least)", low=0.0,
                                 high=1.0, low_open=True)
    plan_age_growth_m_s: float = setting('m/s', 'how fast a robot may depart from its last plan: '
                                         'the shared row\'s radius grows by share x this x the '
                                         'plan\'s age', low=0.0, high=5.0)
    tie_break_offset_m: float = setting('m', 'head-on encounter: the other robot\'s row moves '
                                        'this far to the left (all pass right; 0 = none)',
                                        low=0.0, high=1.0)
    tie_break_angle_rad: float = setting('rad', 'encounters closer to head-on than this get the '
                                         'tie-break', low=0.0, high=math.pi / 2, low_open=True)
    reciprocal_min_speed_m_s: float = setting(
        'm/s', 'the share applies only to a robot whose plan moves at least this fast; one '
        'planning to stand is avoided against its plan with full responsibility (0 = always)',
        low=0.0, high=5.0)

    def check(self, namespace=''):
        """The path layer's own settings (PathLayerSettings over config/path_layer.yaml), read
        here so that a bad ~path_layer key fails at start-up like any other parameter."""
        self.path_layer_settings = PathLayerSettings.from_dict(
            self.path_layer, namespace=namespace + 'path_layer/')


@dataclass
class MissionMonitorSettings(NodeSettings):
    """Private parameters of mission_monitor. Zeros mean 'from the scenario' (see each doc)."""
    DEFAULTS = (('mecanum_nav', 'config/mission_monitor.yaml'),)
    IGNORED_KEYS = DIAGNOSTIC_KEYS

    scenario: str = setting('', 'shipped scenario name or path', accepted='a non-empty string',
                            check=_non_empty)
    out: str = setting('', "report folder ('' = ~/.ros/mecanum_nav/reports/SCENARIO-TIME)")
    rate_hz: float = setting('Hz', 'ground-truth sampling rate; 0 = 1 / Ts', low=0.0, high=100.0)
    progress_period_s: float = setting('s', 'progress line period', low=0.0, high=3600.0,
                                       low_open=True)
    time_limit_s: float = setting('s', "give up after this mission time; 0 = the scenario's "
                                  "duration", low=0.0, high=1e5)
    goal_tolerance_m: float = setting('m', "goal tolerance on ground truth; 0 = max(scenario's, "
                                      "ground_truth_tolerance_m)", low=0.0, high=1.0)
    goal_tolerance_rad: float = setting('rad', "heading tolerance; 0 = max(scenario's, "
                                        "ground_truth_tolerance_rad)", low=0.0, high=math.pi)
    ground_truth_tolerance_m: float = setting(
        'm', 'smallest goal tolerance judged on ground truth (the controller stops on the noisy '
        'estimate)', low=0.0, high=1.0, low_open=True)
    ground_truth_tolerance_rad: float = setting('rad', 'the same for the heading', low=0.0,
                                                high=math.pi, low_open=True)
    settle_s: float = setting('s', 'time within the tolerance that counts as reached', low=0.0,
                              high=60.0)
    min_duration_s: float = setting('s', 'the mission is not done before this time (a robot '
                                    'parked at its goal must still be there then)', low=0.0,
                                    high=1e5)
    clearance_tolerance_m: float = setting('m', 'success needs clearance >= d_safe - this',
                                           low=0.0, high=1.0)
    write_plots: bool = setting('', 'write the PNG figures of the report')
    shutdown_when_done: bool = setting('', 'end the launch when the mission is done')


@dataclass
class SimObstaclesSettings(NodeSettings):
    """Private parameters of sim_obstacles (the scenario player)."""
    DEFAULTS = (('mecanum_nav', 'config/sim_obstacles.yaml'),)
    IGNORED_KEYS = DIAGNOSTIC_KEYS

    scenario: str = setting('', 'shipped scenario name or path', accepted='a non-empty string',
                            check=_non_empty)
    rate_hz: float = setting('Hz', 'ground-truth publication rate', low=0.0, high=200.0,
                             low_open=True)
    start_delay_s: float = setting('s', 'mission start after the first /robot/odometry',
                                   low=0.0, high=600.0)
    frame_id: str = setting('', 'frame of the ground truth', accepted='a non-empty string',
                            check=_non_empty)
    wait_for_robot: bool = setting('', 'start the mission only after /robot/odometry')
    wait_for_controller: bool = setting('', 'and after mpc_dcbf reports ready')


__all__ = ['MpcDcbfSettings', 'MissionMonitorSettings', 'SimObstaclesSettings']
