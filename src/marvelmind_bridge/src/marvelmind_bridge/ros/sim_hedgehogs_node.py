"""sim_hedgehogs: a simulated Marvelmind driver that publishes like upstream hedge_rcv_bin.

Reads the robot's ground truth (/sim/ground_truth) and the moving obstacles' ground truth
(/sim/obstacle_odometry, child_frame_id obstacle_<address>) and publishes, on the relative topics
hedge_pos_ang, hedge_pos_a and hedge_pos, what the hedgehogs would report (see
:mod:`marvelmind_bridge.sim.hedge_sim` for the TDMA, noise, latency, dropout and outlier model).
"""
import os

# OpenBLAS worker threads busy-wait between the filter's tiny matrix products and burn a
# core each in a multi-threaded rospy node; set before numpy is first imported.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import math
import sys

import rospy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry

from marvelmind_nav.msg import hedge_pos, hedge_pos_a, hedge_pos_ang

from marvelmind_bridge.ros import bridge_params as P
from marvelmind_bridge.sim.hedge_sim import HedgehogSimulator, SimConfig

OBSTACLE_FRAME_PREFIX = 'obstacle_'


def yaw_from_quaternion(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class SimHedgehogsNode:
    def __init__(self, config: SimConfig, tick_rate_hz: float, ground_truth_topic: str,
                 obstacle_topic: str):
        self.sim = HedgehogSimulator(config)
        self.bad_obstacle_messages = 0
        self.pub_ang = rospy.Publisher('hedge_pos_ang', hedge_pos_ang, queue_size=100)
        self.pub_a = rospy.Publisher('hedge_pos_a', hedge_pos_a, queue_size=100)
        self.pub_pos = rospy.Publisher('hedge_pos', hedge_pos, queue_size=100)
        self.pub_diag = rospy.Publisher('/diagnostics', DiagnosticArray, queue_size=5)
        rospy.Subscriber(ground_truth_topic, Odometry, self._on_ground_truth, queue_size=20)
        rospy.Subscriber(obstacle_topic, Odometry, self._on_obstacle, queue_size=50)
        self._timer = rospy.Timer(rospy.Duration(1.0 / tick_rate_hz), self._on_tick)
        self._diag_timer = rospy.Timer(rospy.Duration(1.0), self._on_diagnostics)

    def _on_ground_truth(self, msg: Odometry) -> None:
        p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        values = (p.x, p.y, q.x, q.y, q.z, q.w, tw.linear.x, tw.linear.y, tw.angular.z)
        if not all(math.isfinite(v) for v in values):
            rospy.logwarn_throttle(5.0, 'sim_hedgehogs: non-finite ground truth ignored')
            return
        yaw = yaw_from_quaternion(q)
        c, s = math.cos(yaw), math.sin(yaw)
        # Ground-truth twist is in base_link (child frame); the simulator wants map velocities.
        vx = c * tw.linear.x - s * tw.linear.y
        vy = s * tw.linear.x + c * tw.linear.y
        stamp = msg.header.stamp.to_sec() if not msg.header.stamp.is_zero() else \
            rospy.Time.now().to_sec()
        self.sim.update_robot(stamp, p.x, p.y, yaw, vx, vy, tw.angular.z)

    def _on_obstacle(self, msg: Odometry) -> None:
        name = msg.child_frame_id
        try:
            if not name.startswith(OBSTACLE_FRAME_PREFIX):
                raise ValueError(name)
            address = int(name[len(OBSTACLE_FRAME_PREFIX):])
            if not 1 <= address <= 255:
                raise ValueError(name)
        except ValueError:
            self.bad_obstacle_messages += 1
            rospy.logwarn_throttle(5.0, 'sim_hedgehogs: obstacle odometry with child_frame_id %r '
                                   'ignored (expected obstacle_<address 1..255>)' % name)
            return
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        if not all(math.isfinite(x) for x in (p.x, p.y, v.x, v.y)):
            self.bad_obstacle_messages += 1
            return
        stamp = msg.header.stamp.to_sec() if not msg.header.stamp.is_zero() else \
            rospy.Time.now().to_sec()
        self.sim.update_obstacle(address, stamp, p.x, p.y, v.x, v.y)

    def _on_tick(self, _event) -> None:
        try:
            self._emit_due()
        except Exception as exc:   # a rospy.Timer thread ends on an exception: keep ticking
            rospy.logwarn_throttle(5.0, 'sim_hedgehogs: tick failed: %r' % (exc,))

    def _emit_due(self) -> None:
        for s in self.sim.step(rospy.Time.now().to_sec()):
            self.pub_ang.publish(hedge_pos_ang(address=s.address, timestamp_ms=s.timestamp_ms,
                                               x_m=s.x_m, y_m=s.y_m, z_m=s.z_m, flags=s.flags,
                                               angle=s.angle_deg))
            self.pub_a.publish(hedge_pos_a(address=s.address, timestamp_ms=s.timestamp_ms,
                                           x_m=s.x_m, y_m=s.y_m, z_m=s.z_m, flags=s.flags))
            self.pub_pos.publish(hedge_pos(timestamp_ms=s.timestamp_ms, x_m=s.x_m, y_m=s.y_m,
                                           z_m=s.z_m, flags=s.flags))

    def _on_diagnostics(self, _event) -> None:
        now = rospy.Time.now()
        present = self.sim.present_addresses(now.to_sec())
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK if present else DiagnosticStatus.WARN,
            name='sim_hedgehogs: simulated Marvelmind', hardware_id='sim_hedgehogs',
            message=('%d hedgehogs' % len(present)) if present else 'no ground truth received')
        values = dict(self.sim.counts)
        values['present_addresses'] = ' '.join(str(a) for a in present)
        values['bad_obstacle_messages'] = self.bad_obstacle_messages
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        self.pub_diag.publish(DiagnosticArray(header=rospy.Header(stamp=now), status=[status]))


def read_config() -> SimConfig:
    default_robot = [{'address': 5, 'offset_x_m': 0.0, 'offset_y_m': 0.0}]
    config = SimConfig(
        robot_hedgehogs=P.get_robot_hedgehogs('robot_hedgehogs', default_robot),
        total_rate_hz=P.get_float('total_rate_hz', 16.0, 0.05, 200.0),
        latency_s=P.get_float('latency_s', 0.05, 0.0, 5.0),
        noise_enabled=P.get_bool('noise_enabled', True),
        noise_std_m=P.get_float('noise_std_m', 0.02, 0.0, 1.0),
        dropouts_enabled=P.get_bool('dropouts_enabled', True),
        dropout_probability=P.get_float('dropout_probability', 0.02, 0.0, 1.0),
        outliers_enabled=P.get_bool('outliers_enabled', True),
        outlier_probability=P.get_float('outlier_probability', 0.005, 0.0, 1.0),
        outlier_min_m=P.get_float('outlier_min_m', 0.3, 0.0, 100.0),
        outlier_max_m=P.get_float('outlier_max_m', 1.0, 0.0, 100.0),
        seed=P.get_int('seed', 0, 0, 2 ** 31 - 1),
        device_clock_start_ms=P.get_int('device_clock_start_ms', 5000, 0, 2 ** 31 - 1),
        hedgehog_height_m=P.get_float('hedgehog_height_m', 0.25, -10.0, 10.0),
        pair_angle_enabled=P.get_bool('pair_angle_enabled', False),
        pair_angle_offset_deg=P.get_float('pair_angle_offset_deg', 0.0, -360.0, 360.0),
        mark_other_hedgehogs=P.get_bool('mark_other_hedgehogs', True),
        ground_truth_timeout_s=P.get_float('ground_truth_timeout_s', 1.0, 0.0, 60.0,
                                           low_open=True))
    try:
        config.validate()
    except ValueError as exc:
        raise P.ParameterError('parameter ~%s' % exc)
    return config


def main():
    rospy.init_node('sim_hedgehogs')
    try:
        config = read_config()
        tick_rate_hz = P.get_float('tick_rate_hz', 200.0, 1.0, 2000.0)
        ground_truth_topic = P.get_str('ground_truth_topic', '/sim/ground_truth')
        obstacle_topic = P.get_str('obstacle_topic', '/sim/obstacle_odometry')
    except P.ParameterError as exc:
        rospy.logfatal('sim_hedgehogs: %s' % exc)
        sys.exit(2)
    SimHedgehogsNode(config, tick_rate_hz, ground_truth_topic, obstacle_topic)
    rospy.loginfo('sim_hedgehogs: robot hedgehogs %s, %.1f Hz total, noise %s, latency %.3f s'
                  % ([h.address for h in config.robot_hedgehogs], config.total_rate_hz,
                     ('%.3f m' % config.noise_std_m) if config.noise_enabled else 'off',
                     config.latency_s))
    rospy.spin()
