"""Settings of the path layer: one dataclass in the stack's parameter pattern
(``mecanum_common.settings``); every default lives in ``config/path_layer.yaml``."""
from dataclasses import dataclass

from mecanum_common.settings import NodeSettings, ParameterError, setting

HEADINGS = ('goal', 'tangent')


@dataclass
class PathLayerSettings(NodeSettings):
    """Tunables of ``mecanum_nav.planning.layer.PathLayer`` (the scenario ``planner:`` mapping and,
    once wired, the mpc_dcbf node's path-layer parameters)."""

    DEFAULTS = (('mecanum_nav', 'config/path_layer.yaml'),)

    enabled: bool = setting('-', 'plan a path around the static obstacles instead of a bare set-point')
    clearance_margin_m: float = setting('m', 'planned clearance beyond robot_radius + d_safe',
                                        low=0.0, high=1.0)
    line_of_sight: bool = setting(
        '-', 'the MPC tracks the farthest point of the path in free line of sight (the bare goal '
        'once it is in sight; the candidates decide around movers), then the path beyond it at '
        'v_max, instead of the progress reference at speed_fraction')
    sight_margin_m: float = setting('m', 'clearance beyond robot_radius + d_safe a line of sight '
                                    'keeps from the static obstacles', low=0.0, high=1.0)
    speed_fraction: float = setting('-', 'reference speed along the path as a fraction of v_max',
                                    low=0.0, high=1.0, low_open=True)
    heading: str = setting('-', "'goal' holds the goal heading, 'tangent' faces along the path",
                           choices=HEADINGS)
    tangent_blend_m: float = setting('m', "'tangent': turn to the goal heading over this last stretch",
                                     low=0.0, high=10.0)
    goal_tolerance_m: float = setting('m', 'replan when the goal moves more than this',
                                      low=0.0, high=10.0)
    goal_heading_tolerance_rad: float = setting('rad', 'replan when the goal heading changes more '
                                                'than this', low=0.0, high=3.15)
    obstacle_tolerance_m: float = setting('m', 'replan when a static obstacle moves or changes '
                                          'radius by more than this', low=0.0, high=10.0)
    off_path_distance_m: float = setting('m', 'replan when the robot is farther than this from the '
                                         'path', low=0.0, high=100.0, low_open=True)
    progress_min_m: float = setting('m', 'less progress toward the goal than this counts as none',
                                    low=0.0, high=10.0, low_open=True)
    stall_time_s: float = setting('s', 'no progress this long: replan from where the robot is',
                                  low=0.0, high=3600.0, low_open=True)
    stall_timeout_s: float = setting('s', "no progress this long: state 'stalled'",
                                     low=0.0, high=3600.0, low_open=True)
    topology_hysteresis: float = setting('-', 'when static obstacles change, a new path passing one '
                                         'on the other side replaces a still-clear current path '
                                         'only if shorter by this fraction of its rest',
                                         low=0.0, high=1.0)
    parked_obstacle_speed_m_s: float = setting('m/s', 'at a stall replan, moving obstacles slower '
                                               'than this are planned around as static',
                                               low=0.0, high=10.0)
    reached_tolerance_m: float = setting('m', "within this of the goal the layer is 'reached'",
                                         low=0.0, high=10.0, low_open=True)
    window_back_m: float = setting('m', 'the robot projection is searched this far behind the last',
                                   low=0.0, high=100.0)
    window_ahead_m: float = setting('m', '... and this far ahead (plus what the reference ran since)',
                                    low=0.0, high=100.0)

    def check(self, namespace=''):
        if self.stall_timeout_s < self.stall_time_s:
            raise ParameterError('stall_timeout_s', self.stall_timeout_s,
                                 '>= stall_time_s (%g s)' % self.stall_time_s, namespace)
