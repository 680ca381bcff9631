"""visualization_msgs builders for the navigation nodes (rospy side of ``markers.py``).

Every MarkerArray starts with a DELETEALL marker, and every marker has a lifetime of a few
publication periods, so obstacles that disappeared and nodes that stopped leave nothing stale on
screen.
"""
import rospy
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from mecanum_nav import markers


def colour(rgba, alpha=None):
    r, g, b, a = rgba
    return ColorRGBA(r=r, g=g, b=b, a=a if alpha is None else alpha)


def delete_all(frame_id, stamp):
    marker = Marker()
    marker.header.frame_id = frame_id
    marker.header.stamp = stamp
    marker.action = Marker.DELETEALL
    return marker


def base_marker(ns, marker_id, marker_type, frame_id, stamp, lifetime_s):
    marker = Marker()
    marker.header.frame_id = frame_id
    marker.header.stamp = stamp
    marker.ns = ns
    marker.id = int(marker_id)
    marker.type = marker_type
    marker.action = Marker.ADD
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = marker.scale.z = 1.0
    marker.lifetime = rospy.Duration(lifetime_s)
    marker.frame_locked = False
    return marker


def line_strip(ns, marker_id, points, rgba, width, frame_id, stamp, lifetime_s, z=0.01):
    marker = base_marker(ns, marker_id, Marker.LINE_STRIP, frame_id, stamp, lifetime_s)
    marker.scale.x = width
    marker.color = colour(rgba)
    marker.points = [Point(x=px, y=py, z=z) for px, py in points]
    return marker


def disc(ns, marker_id, x, y, radius, rgba, frame_id, stamp, lifetime_s, height=0.02,
         alpha=None):
    marker = base_marker(ns, marker_id, Marker.CYLINDER, frame_id, stamp, lifetime_s)
    marker.pose.position.x, marker.pose.position.y = x, y
    marker.pose.position.z = 0.5 * height
    marker.scale.x = marker.scale.y = 2.0 * radius
    marker.scale.z = height
    marker.color = colour(rgba, alpha)
    return marker


def text(ns, marker_id, x, y, z, content, frame_id, stamp, lifetime_s, height=0.08,
         rgba=markers.COLOURS['text']):
    marker = base_marker(ns, marker_id, Marker.TEXT_VIEW_FACING, frame_id, stamp, lifetime_s)
    marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = x, y, z
    marker.scale.z = height
    marker.color = colour(rgba)
    marker.text = content
    return marker


def obstacle_markers(obstacles, frame_id, stamp, lifetime_s):
    """Tracker markers: disc of the physical radius, ring of the inflated radius, id label.

    ``obstacles``: objects with id, x, y, radius, effective_radius, is_static.
    """
    result = [delete_all(frame_id, stamp)]
    for obstacle in obstacles:
        fill = markers.COLOURS['obstacle_static' if obstacle.is_static else 'obstacle_moving']
        result.append(disc(markers.NS_OBSTACLE_DISCS, obstacle.id, obstacle.x, obstacle.y,
                           obstacle.radius, fill, frame_id, stamp, lifetime_s, height=0.15))
        result.append(line_strip(
            markers.NS_OBSTACLE_INFLATION, obstacle.id,
            markers.circle_points(obstacle.x, obstacle.y, obstacle.effective_radius, 32),
            markers.COLOURS['inflation'][:3] + (0.8,), 0.008, frame_id, stamp, lifetime_s,
            z=0.16))
        label = ('static %d' % obstacle.id) if obstacle.is_static else \
            ('hedgehog %d' % obstacle.id)
        result.append(text(markers.NS_OBSTACLE_LABELS, obstacle.id, obstacle.x, obstacle.y, 0.3,
                           label, frame_id, stamp, lifetime_s, height=0.07))
    return result


def fix_markers(fixes_by_address, robot_address, frame_id, stamp, lifetime_s):
    """Raw hedgehog fixes: one POINTS marker per address (robot red, others light blue)."""
    result = []
    for address in sorted(fixes_by_address):
        fixes = fixes_by_address[address]
        if not fixes:
            continue
        marker = base_marker(markers.NS_HEDGE_FIXES, address, Marker.POINTS, frame_id, stamp,
                             lifetime_s)
        marker.scale.x = marker.scale.y = 0.025
        marker.color = colour(markers.COLOURS['fix_robot' if address == robot_address
                                              else 'fix_other'])
        marker.points = [Point(x=x, y=y, z=0.2) for x, y in fixes]
        result.append(marker)
    return result
