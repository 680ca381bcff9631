"""visualization_msgs builders for the navigation nodes (rospy side of ``markers.py``).

Every MarkerArray starts with a DELETEALL marker, and every marker has a lifetime of a few
publication periods, so obstacles that disappeared and nodes that stopped leave nothing stale on
screen.
"""
import math

import numpy as np
import rospy
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from mecanum_common.conversions import yaw_to_quaternion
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


def navigation_markers(command, status, s, reference, frame, now, lifetime,
                       prediction_marker_every):
    """~markers of mpc_dcbf for one NavigationCommand: arena, footprint, safety circles
    (coloured by barrier state for the obstacles the controller constrained), predicted
    obstacles, homotopy candidates, goal arrow and status text. ``s``: ControllerSettings."""
    state, result = command.state, command.result
    out = [delete_all(frame, now),
           line_strip(markers.NS_ARENA, 0, markers.arena_points(s.arena),
                                  markers.COLOURS['arena'], 0.02, frame, now, 0.0)]
    out[-1].lifetime = rospy.Duration(0)   # redrawn every step anyway; DELETEALL clears it
    footprint_colour, text_colour = markers.safety_colours(status.safety)
    if state is not None:
        out.append(line_strip(
            markers.NS_FOOTPRINT, 0, markers.footprint_points(*state),
            markers.COLOURS[footprint_colour], 0.015, frame, now, lifetime, z=0.05))
    states = {}
    if result is not None and len(command.controller_obstacles) == \
            np.asarray(result.h).shape[-1]:
        states = dict(zip((o.id for o in command.controller_obstacles),
                          markers.barrier_states(result.h, result.active, result.slack)))
    for obstacle in command.obstacles:
        radius = markers.safety_radius(obstacle.radius, s.robot_radius, s.d_safe)
        out.append(line_strip(
            markers.NS_SAFETY, obstacle.id, markers.circle_points(obstacle.x, obstacle.y,
                                                                  radius),
            markers.COLOURS[states.get(obstacle.id, markers.INACTIVE)], 0.02, frame, now,
            lifetime, z=0.03))
        if not obstacle.is_static and math.hypot(obstacle.vx, obstacle.vy) > 1e-6:
            for k, x, y in markers.predicted_obstacle_positions(
                    obstacle.x, obstacle.y, obstacle.vx, obstacle.vy, s.Ts, s.N,
                    prediction_marker_every):
                out.append(disc(
                    markers.NS_PREDICTED_OBSTACLES, obstacle.id * 1000 + k, x, y,
                    obstacle.radius, markers.COLOURS['prediction'], frame, now, lifetime,
                    height=0.01, alpha=markers.fade_alpha(k, s.N)))
    if result is not None and result.candidates:
        drawn = [c for c in result.candidates if c[1] is not None]
        for index, ((_, style, width), candidate) in enumerate(zip(
                markers.candidate_styles(result.candidates, result.topology), drawn)):
            out.append(line_strip(
                markers.NS_CANDIDATES, index, [(p[0], p[1]) for p in candidate[1]],
                markers.COLOURS[style], width, frame, now, lifetime, z=0.04))
    if reference is not None:
        arrow = base_marker(markers.NS_GOAL, 0, Marker.ARROW, frame, now,
                                        lifetime)
        arrow.pose.position.x, arrow.pose.position.y = (float(v) for v in
                                                        reference.final_pose()[:2])
        q = yaw_to_quaternion(reference.final_pose()[2])
        arrow.pose.orientation.x, arrow.pose.orientation.y = q[0], q[1]
        arrow.pose.orientation.z, arrow.pose.orientation.w = q[2], q[3]
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.25, 0.04, 0.04
        arrow.color = colour(markers.COLOURS['goal'])
        out.append(arrow)
    if state is not None:
        note = None
        if command.text:
            note = ('stop: %s' if result is None else 'hold: %s') % command.text
        content = markers.status_text(
            status.mode_name, status.min_barrier, status.solve_time, status.success or
            result is None, status.solver_status if status.fallback_used else None,
            status.num_active_constraints, status.num_obstacles, status.distance_to_goal,
            safety=status.safety, note=note)
        out.append(text(markers.NS_STATUS_TEXT, 0, state[0], state[1] + 0.45,
                        0.3, content, frame, now, lifetime, rgba=markers.COLOURS[text_colour]))
    return MarkerArray(markers=out)
