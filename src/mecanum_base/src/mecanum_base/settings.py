"""Settings of the three mecanum_base nodes (ROS-free): one dataclass per node on the stack's
``NodeSettings`` pattern, every default in the package's config YAML.

The geometry and wheel limits are the robot description's (config/robot.yaml, read through
``mecanum_base.robot``, as the controller reads them): no node YAML may repeat them, and a
private parameter of the same name overrides them for that node only (the tests do). The launch
files load base.yaml into every node, so sim_base and motor_driver accept (and ignore) exactly
base_node's keys, and reject any other unknown key.
"""
import dataclasses
from dataclasses import dataclass
from typing import List

from mecanum_base.kinematics import MecanumGeometry
from mecanum_base.odometry import OdometryNoise
from mecanum_base.robot import BASE_PARAMETERS, ROBOT_YAML, robot_description
from mecanum_base.sim.wheel_sim import WheelSimSettings
from mecanum_common.settings import NodeSettings, ParameterError, setting

PACKAGE = 'mecanum_base'
BASE_YAML = (PACKAGE, 'config/base.yaml')
# diagnostic_updater reads ~diagnostic_period itself (the ROS convention, default 1 s).
LIBRARY_KEYS = ('diagnostic_period',)


def _non_empty(value):
    return bool(value.strip())


def _frame(doc):
    return setting('', doc, check=_non_empty, accepted='a non-empty frame name')


@dataclass
class GeometrySettings(NodeSettings):
    """The base's geometry and wheel limits, read by all three nodes. Their defaults are the
    robot description (config/robot.yaml); the YAML files of ``DEFAULTS`` hold the rest."""

    DEFAULTS = (BASE_YAML,)
    IGNORED_KEYS = LIBRARY_KEYS

    @classmethod
    def defaults(cls):
        """The YAML files' defaults plus the robot description's geometry and limits. A YAML
        file of ``DEFAULTS`` that repeats one of those is an error: it could disagree with the
        description the controller reads."""
        files = super().defaults()
        repeated = sorted(set(files) & set(BASE_PARAMETERS))
        if repeated:
            raise ParameterError(repeated[0], files[repeated[0]], 'no default in %s: the robot '
                                 'description %s owns it' % (
                                     ', '.join(path for _, path in cls.DEFAULTS), ROBOT_YAML[1]))
        return dict(files, **robot_description().base_parameters())

    wheel_radius_m: float = setting('m', 'Mecanum wheel radius', low=0.0, low_open=True)
    half_wheelbase_m: float = setting('m', 'lx: robot centre to the front/rear axle',
                                      low=0.0, low_open=True)
    half_track_m: float = setting('m', 'ly: robot centre to the left/right wheel contact',
                                  low=0.0, low_open=True)
    max_wheel_speed_rad_s: float = setting(
        'rad/s', 'fastest wheel; above it all wheels are scaled by one factor',
        low=0.0, low_open=True)
    max_wheel_accel_rad_s2: float = setting(
        'rad/s^2', 'wheel acceleration limit in base_node; 0 = off', low=0.0)

    def geometry(self) -> MecanumGeometry:
        """The kinematic geometry (identity motor polarity; motor_driver overrides it)."""
        return MecanumGeometry(self.wheel_radius_m, self.half_wheelbase_m, self.half_track_m,
                               self.max_wheel_speed_rad_s, self.max_wheel_accel_rad_s2)


@dataclass
class BaseNodeSettings(GeometrySettings):
    """base_node: /cmd_vel -> /wheel_cmd, /wheel_states -> /odom (config/base.yaml)."""

    rate_hz: float = setting('Hz', '/wheel_cmd publication rate', low=1.0, high=1000.0)
    cmd_vel_timeout: float = setting('s', 'no /cmd_vel for this long -> wheels 0',
                                     low=0.0, high=10.0, low_open=True)
    max_feedback_gap_s: float = setting('s', '/wheel_states gaps longer than this are not '
                                        'integrated', low=0.0, high=10.0, low_open=True)
    odom_frame: str = _frame('frame of /odom and parent of the tf')
    base_frame: str = _frame('child frame of /odom and of the tf')
    publish_tf: bool = setting('', 'broadcast tf odom -> base_link')
    position_variance_per_m: float = setting('m^2/m', 'added to var(x), var(y) per metre '
                                             'travelled', low=0.0)
    yaw_variance_per_rad: float = setting('rad^2/rad', 'added to var(yaw) per radian turned',
                                          low=0.0)
    yaw_variance_per_m: float = setting('rad^2/m', 'added to var(yaw) per metre travelled',
                                        low=0.0)
    linear_velocity_variance: float = setting('(m/s)^2', 'variance of the reported vx, vy',
                                              low=0.0)
    angular_velocity_variance: float = setting('(rad/s)^2', 'variance of the reported wz',
                                               low=0.0)

    def noise(self) -> OdometryNoise:
        return OdometryNoise(self.position_variance_per_m, self.yaw_variance_per_rad,
                             self.yaw_variance_per_m, self.linear_velocity_variance,
                             self.angular_velocity_variance)


def _own_keys(settings_class):
    """Names of the fields a node's settings add to the shared geometry."""
    shared = {f.name for f in dataclasses.fields(GeometrySettings)}
    return {f.name for f in dataclasses.fields(settings_class)} - shared


def _base_node_keys_except(settings_class):
    """base_node's keys of base.yaml that another node loads with it but does not use."""
    return tuple(sorted(_own_keys(BaseNodeSettings) - _own_keys(settings_class)))


@dataclass
class SimBaseSettings(GeometrySettings):
    """sim_base: the simulated base (config/base.yaml, then config/sim_base.yaml)."""

    DEFAULTS = (BASE_YAML, (PACKAGE, 'config/sim_base.yaml'))

    time_constant_s: float = setting('s', 'first-order lag of each wheel (0 = instant)',
                                     low=0.0, high=10.0)
    process_noise_std_rad_s: float = setting('rad/s', 'noise on the real wheel speeds (slip)',
                                             low=0.0, high=100.0)
    encoder_noise_std_rad_s: float = setting('rad/s', 'noise on the reported wheel speeds only',
                                             low=0.0, high=100.0)
    seed: int = setting('-', 'noise generator seed', low=0)
    physics_rate_hz: float = setting('Hz', 'physics steps per simulated second (and /clock '
                                     'ticks)', low=10.0, high=2000.0)
    publish_rate_hz: float = setting('Hz', '/wheel_states and /sim/ground_truth rate, at most '
                                     'physics_rate_hz', low=1.0, high=2000.0)
    publish_clock: bool = setting('', 'own /clock (needs /use_sim_time true for the others)')
    speed: float = setting('-', 'real-time factor of the simulated clock', low=0.01, high=100.0)
    wheel_cmd_timeout_s: float = setting('s', 'no /wheel_cmd for this long -> wheels stop',
                                         low=0.0, high=10.0, low_open=True)
    map_frame: str = _frame('frame of /sim/ground_truth')
    base_frame: str = _frame('child frame of /sim/ground_truth')
    initial_x: float = setting('m', 'start x in map (the launch file sets the scenario start)')
    initial_y: float = setting('m', 'start y in map')
    initial_yaw: float = setting('rad', 'start heading in map')

    def check(self, namespace=''):
        if self.publish_rate_hz > self.physics_rate_hz:
            raise ParameterError('publish_rate_hz', self.publish_rate_hz,
                                 'a finite number in [1, physics_rate_hz = %g] Hz'
                                 % self.physics_rate_hz, namespace)

    def wheel_sim(self) -> WheelSimSettings:
        """The simulated wheels' dynamics; the motors' hard limit is the geometry's speed limit."""
        return WheelSimSettings(self.time_constant_s, self.max_wheel_speed_rad_s,
                                self.process_noise_std_rad_s, self.encoder_noise_std_rad_s,
                                self.seed)


def _is_polarity(values):
    return all(type(v) is int and v in (1, -1) for v in values)


@dataclass
class MotorDriverSettings(GeometrySettings):
    """motor_driver: the serial motor board (config/base.yaml, then config/motor_driver.yaml)."""

    DEFAULTS = (BASE_YAML, (PACKAGE, 'config/motor_driver.yaml'))

    port: str = setting('', 'serial device of the motor board', check=_non_empty,
                        accepted='a non-empty device path')
    baud: int = setting('Bd', 'baud rate', low=1200, high=4000000)
    encoder_ticks_per_rev: float = setting('ticks/rev', 'encoder counts per wheel revolution '
                                           '(after the gearbox)', low=0.0, low_open=True)
    send_rate_hz: float = setting('Hz', 'V frames (the board\'s heartbeat)', low=5.0, high=500.0)
    wheel_cmd_timeout_s: float = setting('s', '/wheel_cmd older than this -> zeros are sent',
                                         low=0.0, high=10.0, low_open=True)
    reconnect_period_s: float = setting('s', 'between attempts to reopen a lost port',
                                        low=0.01, high=60.0)
    wheel_directions: List[int] = setting(
        '-', 'motor polarity FL, FR, RL, RR: -1 for a motor that turns backwards', length=4,
        check=_is_polarity, accepted='a list of four values, each +1 or -1 (order FL, FR, RL, RR)')

    def geometry(self) -> MecanumGeometry:
        return dataclasses.replace(super().geometry(),
                                   wheel_directions=tuple(self.wheel_directions))


SimBaseSettings.IGNORED_KEYS = LIBRARY_KEYS + _base_node_keys_except(SimBaseSettings)
MotorDriverSettings.IGNORED_KEYS = LIBRARY_KEYS + _base_node_keys_except(MotorDriverSettings)

NODE_SETTINGS = {'base_node': BaseNodeSettings, 'sim_base': SimBaseSettings,
                 'motor_driver': MotorDriverSettings}
"""Settings class per node name, for the README tables and the tests."""

__all__ = ['GeometrySettings', 'BaseNodeSettings', 'SimBaseSettings', 'MotorDriverSettings',
           'NODE_SETTINGS']
