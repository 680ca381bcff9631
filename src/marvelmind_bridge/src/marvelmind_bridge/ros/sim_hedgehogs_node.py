"""sim_hedgehogs: a simulated Marvelmind driver that publishes like upstream hedge_rcv_bin.

Reads the robot's ground truth (/sim/ground_truth) and the moving obstacles' ground truth
(/sim/obstacle_odometry, child_frame_id obstacle_<address>) and publishes, on the relative topics
hedge_pos_ang, hedge_pos_a and hedge_pos, what the hedgehogs would report (see
:mod:`marvelmind_bridge.sim.hedge_sim` for the TDMA, noise, latency, dropout and outlier model).

A fleet (``~robots``: name -> hedgehogs) shares the one simulated system: every robot's ground
truth comes from NAME/sim/ground_truth, and each robot's driver topics (NAME/hedge_pos_ang, ...)
carry every sample as that robot's host receives it (flags bit 6 on the others' hedgehogs).
"""
import os

# OpenBLAS worker threads busy-wait between the filter's tiny matrix products and burn a
# core each in a multi-threaded rospy node; set before numpy is first imported.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import math

import rospy
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from std_msgs.msg import UInt8MultiArray

from marvelmind_nav.msg import hedge_pos, hedge_pos_a, hedge_pos_ang

from rospy.names import ns_join

from mecanum_common.conversions import quaternion_to_yaw
from mecanum_common.ros.node import guarded_timer, make_updater, read_settings

from marvelmind_bridge.settings import SimHedgehogsSettings
from marvelmind_bridge.sim.hedge_sim import HedgehogSimulator

OBSTACLE_FRAME_PREFIX = 'obstacle_'
DIAGNOSTIC_NAME = 'simulated Marvelmind'
DRIVER_TOPICS = (('hedge_pos_ang', hedge_pos_ang), ('hedge_pos_a', hedge_pos_a),
                 ('hedge_pos', hedge_pos))


def in_namespace(namespace, topic):
    """``topic`` in a robot's namespace (relative to this node's), or as given for ''."""
    return ns_join(namespace, topic) if namespace else topic


class SimHedgehogsNode:
    def __init__(self, settings: SimHedgehogsSettings):
        fleet = settings.fleet_robots()
        self.sim = HedgehogSimulator(settings.sim_config(), fleet)
        self.bad_obstacle_messages = 0
        # robot name -> its namespace ('' = this node's, the single robot's)
        self.namespaces = {name: name for name in fleet} if fleet else {'': ''}
        self.publishers = {
            name: tuple(rospy.Publisher(in_namespace(ns, topic), kind, queue_size=100)
                        for topic, kind in DRIVER_TOPICS)
            for name, ns in self.namespaces.items()}
        self.updater = make_updater('sim_hedgehogs')
        self.updater.add(DIAGNOSTIC_NAME, self._diagnose)
        for name, ns in self.namespaces.items():
            rospy.Subscriber(in_namespace(ns, settings.ground_truth_topic), Odometry,
                             self._on_ground_truth, callback_args=name, queue_size=20)
        rospy.Subscriber(settings.obstacle_topic, Odometry, self._on_obstacle, queue_size=50)
        rospy.Subscriber(settings.silent_topic, UInt8MultiArray, self._on_silent, queue_size=5)
        self._timer = guarded_timer(1.0 / settings.tick_rate_hz, self._on_tick, 'sim_hedgehogs')
        self._diag_timer = guarded_timer(1.0, lambda _e: self.updater.force_update(),
                                         "sim_hedgehogs")

    def _on_ground_truth(self, msg: Odometry, robot: str) -> None:
        p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        values = (p.x, p.y, q.x, q.y, q.z, q.w, tw.linear.x, tw.linear.y, tw.angular.z)
        if not all(math.isfinite(v) for v in values):
            rospy.logwarn_throttle(5.0, 'sim_hedgehogs: non-finite ground truth ignored')
            return
        yaw = quaternion_to_yaw(q.x, q.y, q.z, q.w)
        c, s = math.cos(yaw), math.sin(yaw)
        # Ground-truth twist is in base_link (child frame); the simulator wants map velocities.
        vx = c * tw.linear.x - s * tw.linear.y
        vy = s * tw.linear.x + c * tw.linear.y
        stamp = msg.header.stamp.to_sec() if not msg.header.stamp.is_zero() else \
            rospy.Time.now().to_sec()
        self.sim.update_robot(stamp, p.x, p.y, yaw, vx, vy, tw.angular.z, robot=robot)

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
        try:
            self.sim.update_obstacle(address, stamp, p.x, p.y, v.x, v.y)
        except ValueError as error:   # the address of a robot's hedgehog
            self.bad_obstacle_messages += 1
            rospy.logwarn_throttle(5.0, 'sim_hedgehogs: obstacle odometry ignored: %s' % error)

    def _on_silent(self, msg: UInt8MultiArray) -> None:
        silent = sorted(bytearray(msg.data))   # uint8[] arrives as bytes
        if set(silent) != self.sim.silent:
            rospy.loginfo('sim_hedgehogs: silent hedgehogs now %s' % (silent or 'none'))
        self.sim.set_silent(silent)

    def _on_tick(self, _event) -> None:
        samples = self.sim.step(rospy.Time.now().to_sec())
        for name, (pub_ang, pub_a, pub_pos) in self.publishers.items():
            for s in self.sim.received_by(samples, name):
                pub_ang.publish(hedge_pos_ang(address=s.address, timestamp_ms=s.timestamp_ms,
                                              x_m=s.x_m, y_m=s.y_m, z_m=s.z_m, flags=s.flags,
                                              angle=s.angle_deg))
                pub_a.publish(hedge_pos_a(address=s.address, timestamp_ms=s.timestamp_ms,
                                          x_m=s.x_m, y_m=s.y_m, z_m=s.z_m, flags=s.flags))
                pub_pos.publish(hedge_pos(timestamp_ms=s.timestamp_ms, x_m=s.x_m, y_m=s.y_m,
                                          z_m=s.z_m, flags=s.flags))

    def _diagnose(self, status):
        present = self.sim.present_addresses(rospy.Time.now().to_sec())
        if present:
            status.summary(DiagnosticStatus.OK, '%d hedgehogs' % len(present))
        else:
            status.summary(DiagnosticStatus.WARN, 'no ground truth received')
        for key, value in self.sim.counts.items():
            status.add(key, value)
        status.add('present_addresses', ' '.join(str(a) for a in present))
        status.add('silent_addresses', ' '.join(str(a) for a in sorted(self.sim.silent)))
        status.add('bad_obstacle_messages', self.bad_obstacle_messages)
        return status


def main():
    rospy.init_node('sim_hedgehogs')
    settings = read_settings(SimHedgehogsSettings)
    SimHedgehogsNode(settings)
    robots = {name: [h['address'] for h in hedgehogs] for name, hedgehogs in
              settings.robots.items()} or [h['address'] for h in settings.robot_hedgehogs]
    rospy.loginfo('sim_hedgehogs: robot hedgehogs %s, %.1f Hz total, noise %s, latency %.3f s%s'
                  % (robots, settings.total_rate_hz,
                     ('%.3f m' % settings.noise_std_m) if settings.noise_enabled else 'off',
                     settings.latency_s, (', robot hedgehogs reboot at %.1f s'
                                          % settings.reboot_at_s) if settings.reboot_at_s else ''))
    rospy.spin()
