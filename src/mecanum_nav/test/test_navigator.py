"""The navigator through every mode transition, with real CasADi solves (no ROS)."""
import dataclasses
import math

import numpy as np
import pytest

from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.model import step_kinematics
from mecanum_nav.navigation import policy
from mecanum_nav.navigation.modes import Action, Level, Mode, Reason
from mecanum_nav.navigation.navigator import Navigator, ObstacleReport, PoseEstimate, \
    grown_discs, translation_safe
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.offline.simulator import navigator_settings

TS = 0.1


@pytest.fixture(scope='module')
def controller():
    return MpcController(ControllerSettings(N=10, max_obstacles=3))


def make(controller, **options):
    controller.update_settings(homotopy_candidates=1)
    controller.reset()
    defaults = dict(path_layer={'enabled': False})
    defaults.update(options)
    return Navigator(controller, navigator_settings(**defaults))


def driving_to_goal(controller, **options):
    """(navigator, state): a navigator stepped once at the origin, then given the goal
    (1.5, 0, 0) at t = 0.1 s."""
    nav = make(controller, **options)
    state = np.zeros(3)
    drive(nav, state, 0.0, 1)
    nav.submit_goal(0.1, (1.5, 0.0, 0.0))
    return nav, state


def post(x, y, radius=0.1, id=1000, vx=0.0, vy=0.0):
    return ObstacleState(x=x, y=y, vx=vx, vy=vy, radius=radius, id=id,
                         is_static=vx == 0.0 and vy == 0.0)


def drive(navigator, state, now, steps, obstacles=(), yaw_std=0.0):
    """Step the navigator on the controller's own model; returns the last command,
    the state and the time."""
    command = None
    for _ in range(steps):
        command = navigator.step(now, PoseEstimate(now, state, (0, 0, 0, 0), yaw_std),
                                 ObstacleReport(now, now, list(obstacles)))
        state = step_kinematics(state, command.twist, TS)
        now += TS
    return command, state, now


def test_reasons_are_distinct_and_typed():
    assert len(Reason.__members__) == len(list(Reason))
    assert all(isinstance(r.action, Action) and isinstance(r.level, Level) for r in Reason)
    assert [int(m) for m in Mode] == [0, 1, 2, 3, 4, 5]   # ControllerStatus.MODE_*


def test_start_up_stops_until_pose_and_obstacles(controller):
    nav = make(controller)
    command = nav.step(0.0, None, None)
    assert (command.mode, command.reason) == (Mode.STOPPED, Reason.NO_POSE)
    assert not command.controller_ran and np.all(command.twist == 0.0)
    command = nav.step(0.1, PoseEstimate(0.1, np.zeros(3)), None)
    assert command.reason == Reason.NO_OBSTACLES and command.mode == Mode.STOPPED
    command = nav.step(0.2, None, ObstacleReport(0.2, 0.2, []))
    assert (command.mode, command.reason) == (Mode.IDLE, Reason.NO_GOAL)
    assert command.controller_ran   # the hold runs the controller, barrier active


def test_goal_refusals_name_the_problem(controller):
    nav = make(controller)
    drive(nav, np.zeros(3), 0.0, 1, [post(1.0, 0.0)])
    assert 'outside the arena' in nav.submit_goal(0.1, (9.0, 0.0, 0.0))
    command, _, _ = drive(nav, np.zeros(3), 0.1, 1, [post(1.0, 0.0)])
    assert (command.mode, command.reason) == (Mode.STOPPED, Reason.GOAL_REFUSED)
    assert 'outside the arena' in command.text and command.level == Level.WARN
    assert 'safety circle of obstacle 1000' in nav.submit_goal(0.2, (1.1, 0.0, 0.0))
    assert "frame 'odom'" in nav.submit_goal(0.3, (1.0, 1.0, 0.0), 'odom')
    assert nav.submit_goal(0.4, (float('nan'), 0.0, 0.0)) == 'not finite'
    assert nav.counts['rejected_goals'] == 4


def test_goal_reached_pushed_off_and_back(controller):
    nav = make(controller)
    state = np.zeros(3)
    drive(nav, state, 0.0, 1)
    assert nav.submit_goal(0.1, (0.6, 0.0, 0.0)) == ''
    command, state, now = drive(nav, state, 0.1, 1)
    assert (command.mode, command.reason) == (Mode.SETPOINT, Reason.NONE)
    command, state, now = drive(nav, state, now, 60)
    assert command.mode == Mode.GOAL_REACHED and command.reason == Reason.GOAL_REACHED
    assert math.hypot(state[0] - 0.6, state[1]) <= nav.goal_tolerance_m
    # pushed 0.3 m off: the navigator drives back and arrives again
    command, state, now = drive(nav, state + np.array([0.0, 0.3, 0.0]), now, 1)
    assert command.mode == Mode.SETPOINT and nav.counts['pushed_off'] == 1
    command, state, now = drive(nav, state, now, 60)
    assert command.mode == Mode.GOAL_REACHED


def test_goal_taken_is_stalled_then_clears(controller):
    nav, state = driving_to_goal(controller, goal_taken_s=0.5)
    taker = post(1.5, 0.05, id=7, vx=1e-3)   # a mover parked on the goal
    command, state, now = drive(nav, state, 0.1, 4, [taker])
    assert command.mode == Mode.SETPOINT       # not yet goal_taken_s
    command, state, now = drive(nav, state, now, 3, [taker])
    assert (command.mode, command.reason) == (Mode.STALLED, Reason.GOAL_TAKEN)
    assert 'obstacle 7' in command.text and command.level == Level.WARN
    command, state, now = drive(nav, state, now, 1, [])
    assert (command.mode, command.reason) == (Mode.SETPOINT, Reason.NONE)


def test_bare_goal_without_progress_stalls(controller):
    nav, state = driving_to_goal(controller, stall_timeout_s=2.0)
    wall = [post(0.55, y, radius=0.1, id=1000 + i) for i, y in enumerate((-0.2, 0.0, 0.2))]
    command, state, now = drive(nav, state, 0.1, 40, wall)
    assert (command.mode, command.reason) == (Mode.STALLED, Reason.STALLED)
    assert 'no progress toward the goal' in command.text


def test_stale_inputs_and_operator_stop(controller):
    nav = make(controller)
    pose = PoseEstimate(0.0, np.zeros(3))
    report = ObstacleReport(0.0, 0.0, [post(1.0, 1.0)])
    assert nav.step(0.0, pose, report).mode == Mode.IDLE
    command = nav.step(0.1 + nav.options.odometry_timeout_s, None, None)
    assert (command.reason, command.level) == (Reason.POSE_STALE, Level.ERROR)
    assert "Haven't received /robot/odometry" in command.text
    assert nav.counts['stale_stops'] == 1
    now = 0.2 + nav.options.obstacles_timeout_s
    command = nav.step(now, PoseEstimate(now, np.zeros(3)), None)
    assert (command.reason, command.reason.action) == (Reason.OBSTACLES_STALE, Action.HOLD)
    assert command.controller_ran and command.obstacles   # held with the last obstacles
    now += nav.options.obstacles_grace_s
    command = nav.step(now, PoseEstimate(now, np.zeros(3)), None)
    assert (command.mode, command.reason) == (Mode.STOPPED, Reason.OBSTACLES_LOST)
    nav.set_operator_stop(True)
    command = nav.step(now, PoseEstimate(now, np.zeros(3)), ObstacleReport(now, now, []))
    assert (command.mode, command.reason) == (Mode.STOPPED, Reason.OPERATOR_STOP)
    nav.set_operator_stop(False)
    assert nav.step(now + 0.1, PoseEstimate(now + 0.1, np.zeros(3)),
                    ObstacleReport(now, now + 0.1, [])).mode == Mode.IDLE


def test_heading_uncertain_acquires_where_clear_and_holds_where_not(controller):
    nav = make(controller)
    drive(nav, np.array([1.0, 1.0, 0.0]), 0.0, 1)
    nav.submit_goal(0.1, (2.0, 1.0, 0.0))
    command, _, _ = drive(nav, np.array([1.0, 1.0, 0.0]), 0.1, 1, yaw_std=1.0)
    assert command.reason == Reason.HEADING_ACQUISITION and not command.controller_ran
    assert command.twist[0] > 0.0 and command.twist[1] == 0.0 == command.twist[2]
    boxed = [post(1.0 + dx, 1.0 + dy, id=1000 + i) for i, (dx, dy) in
             enumerate(((0.45, 0.0), (-0.45, 0.0), (0.0, 0.45), (0.0, -0.45)))]
    nav = make(controller)
    drive(nav, np.array([1.0, 1.0, 0.0]), 0.0, 1, boxed)
    nav.submit_goal(0.1, (2.0, 2.0, 0.0))
    command, _, _ = drive(nav, np.array([1.0, 1.0, 0.0]), 0.1, 1, boxed, yaw_std=1.0)
    assert command.reason == Reason.HEADING_UNCERTAIN and command.controller_ran
    assert 'no room' in command.text


def test_waiting_for_mission_start_and_trajectory(controller):
    from mecanum_nav.scenario import load_scenario
    nav = make(controller)
    nav.load_scenario(load_scenario('square_free'), wait_for_start=True)
    command, state, now = drive(nav, np.zeros(3), 0.0, 2)
    assert (command.mode, command.reason) == (Mode.TRAJECTORY, Reason.WAITING_FOR_START)
    nav.start_mission(now)
    command, state, now = drive(nav, state, now, 2)
    assert (command.mode, command.reason) == (Mode.TRAJECTORY, Reason.NONE)


def test_failed_step_stops_and_recovers(controller):
    nav = make(controller)
    command = nav.step(0.0, PoseEstimate(0.0, np.array([np.nan, 0.0, 0.0])),
                       ObstacleReport(0.0, 0.0, []))
    assert (command.mode, command.reason) == (Mode.STOPPED, Reason.STEP_FAILED)
    assert command.level == Level.ERROR and nav.counts['errors'] == 1
    command = nav.step(0.1, PoseEstimate(0.1, np.zeros(3)), ObstacleReport(0.1, 0.1, []))
    assert command.mode == Mode.IDLE


def test_path_layer_refuses_a_sealed_goal(controller):
    nav = make(controller, path_layer={'enabled': True})
    wall = [post(1.2, -0.5 + 0.3 * i, radius=0.12, id=1000 + i) for i in range(11)]
    drive(nav, np.array([0.2, 1.0, 0.0]), 0.0, 1, wall)
    assert nav.submit_goal(0.1, (2.2, 1.0, 0.0)) == ''
    command, _, _ = drive(nav, np.array([0.2, 1.0, 0.0]), 0.1, 1, wall)
    assert (command.mode, command.reason) == (Mode.STOPPED, Reason.GOAL_REFUSED)
    assert 'goal rejected' in command.text
    # the planner saw all eleven posts; the controller its three slots
    assert len(command.obstacles) == 11 and len(command.controller_obstacles) == 3


def test_controller_slots_go_to_the_most_threatening(controller):
    nav = make(controller)
    far_fast = post(2.4, 0.0, id=9, vx=-1.0)         # 2.4 m away, closing at 1 m/s
    near_posts = [post(0.0, y, id=1000 + i) for i, y in enumerate((1.2, -1.2, 1.5, -1.5))]
    command, _, _ = drive(nav, np.zeros(3), 0.0, 1, near_posts + [far_fast])
    ids = [o.id for o in command.controller_obstacles]
    assert 9 in ids and len(ids) == 3 and len(command.obstacles) == 5


def test_reachable_clearance_by_hand():
    robot = (0.0, 0.0)
    # static at 2 m: 2 - (0.235 + 0.1 + 0.03) - 0.26 * 2 = 1.115
    assert policy.reachable_clearance(robot, post(2.0, 0.0), 0.235, 0.03, 0.26, 2.0) == \
        pytest.approx(1.115)
    # closing at 1 m/s from 3 m: |3 - 2| - 0.365 - 0.52 = 0.115 at t = 2
    assert policy.reachable_clearance(robot, post(3.0, 0.0, vx=-1.0), 0.235, 0.03, 0.26,
                                      2.0) == pytest.approx(0.115)
    # leaving at 1 m/s from 1 m: the minimum is now, 1 - 0.365 = 0.635
    assert policy.reachable_clearance(robot, post(1.0, 0.0, vx=1.0), 0.235, 0.03, 0.26,
                                      2.0) == pytest.approx(0.635)
    ranked = policy.rank_threats(robot, [post(1.0, 0.0, id=1, vx=1.0), post(2.0, 0.0, id=2),
                                         post(3.0, 0.0, id=3, vx=-1.0)], 0.235, 0.03, 0.26, 2.0)
    assert [o.id for o in ranked] == [3, 1, 2]


def test_path_layer_goal_boxed_in_by_parked_movers_stalls(controller):
    nav = make(controller, path_layer={'enabled': True, 'stall_time_s': 1.0,
                                       'stall_timeout_s': 2.0})
    state = np.array([1.0, 1.0, 0.0])
    box = [post(1.0 + dx, 1.0 + dy, id=11 + i, vx=1e-4) for i, (dx, dy) in
           enumerate(((0.45, 0.0), (-0.45, 0.0), (0.0, 0.45), (0.0, -0.45)))]
    drive(nav, state, 0.0, 1, box)
    assert nav.submit_goal(0.1, (2.2, 2.2, 0.0)) == ''
    # it edges toward the goal inside the box (progress), then makes none for stall_timeout_s
    command, state, now = drive(nav, state, 0.1, 60, box)
    assert (command.mode, command.reason) == (Mode.STALLED, Reason.STALLED)
    assert 'no progress toward the goal' in command.text and command.level == Level.WARN
    assert command.controller_ran   # still trying, barrier active


def test_a_free_straight_line_is_tracked_as_the_bare_goal_a_bent_path_as_the_path(controller):
    goal = (2.0, 1.0, 0.0)
    for posts, straight in (([], True), ([post(1.0, 1.0, radius=0.15)], False)):
        nav = make(controller, path_layer={'enabled': True})
        drive(nav, np.array([0.0, 1.0, 0.0]), 0.0, 1, posts)
        nav.submit_goal(0.1, goal)
        command, _, _ = drive(nav, np.array([0.0, 1.0, 0.0]), 0.1, 1, posts)
        assert command.mode == Mode.SETPOINT and nav.path_layer.status.plan.path.is_straight == \
            straight
        at_goal = np.allclose(command.x_ref, np.tile(goal, (len(command.x_ref), 1)))
        assert at_goal == straight   # the bare goal, or the planned path around the post
    nav = make(controller, path_layer={'enabled': True, 'line_of_sight': False})
    drive(nav, np.array([0.0, 1.0, 0.0]), 0.0, 1)
    nav.submit_goal(0.1, goal)
    command, _, _ = drive(nav, np.array([0.0, 1.0, 0.0]), 0.1, 1)
    assert command.x_ref[1, 0] < 0.1   # switched off: the path reference, 0.8 v_max from the start


# -- the barrier in every mode (issue 18 part 4) --------------------------------------------------

def test_before_the_first_obstacles_the_hold_keeps_the_static_obstacles(controller):
    nav = make(controller)
    # 0.3 m from a post of radius 0.1: inside its safety circle (0.235 + 0.1 + 0.03 = 0.365 m)
    nav.static_obstacles = [post(0.3, 0.0)]
    command = nav.step(0.0, PoseEstimate(0.0, np.zeros(3)), None)
    assert (command.mode, command.reason, command.reason.action) == (
        Mode.STOPPED, Reason.NO_OBSTACLES, Action.HOLD)
    assert command.controller_ran and [o.id for o in command.controller_obstacles] == [1000]
    assert command.twist[0] < -0.01   # the barrier backs it away from the post (at +x)
    nav = make(controller)            # nothing configured: held still, barrier with no obstacle
    command = nav.step(0.0, PoseEstimate(0.0, np.zeros(3)), None)
    assert command.controller_ran and np.allclose(command.twist, 0.0, atol=1e-4)


def test_grown_discs_by_hand():
    report = ObstacleReport(1.0, 1.0, [post(1.0, 0.0, vx=-0.2), post(0.0, 2.0, vx=0.8, id=8),
                                       post(2.0, 2.0, id=1000)])
    # age 0.6 s: 0.1 + max(0.5, 0.2) * 0.6 = 0.4 (still, at the last position); 0.1 + 0.8 * 0.6
    # = 0.58 (its own speed is the larger); the static post unchanged; + 0.02 robot inflation
    discs = grown_discs(report, 1.6, 0.5, 1.0, 0.02)
    assert [(d.x, d.y, d.vx, d.vy) for d in discs] == [(1.0, 0.0, 0.0, 0.0), (0.0, 2.0, 0.0, 0.0),
                                                     (2.0, 2.0, 0.0, 0.0)]
    assert [d.radius for d in discs] == pytest.approx([0.42, 0.60, 0.12])
    assert grown_discs(report, 11.0, 0.5, 1.0)[0].radius == pytest.approx(1.1)   # the cap


def test_a_lost_array_holds_with_grown_discs(controller):
    nav = make(controller)
    mover = post(0.6, 0.0, vx=-0.1, id=5)
    nav.step(0.0, PoseEstimate(0.0, np.zeros(3)), ObstacleReport(0.0, 0.0, [mover]))
    now = nav.options.obstacles_timeout_s + nav.options.obstacles_grace_s + 0.1   # 1.6 s
    command = nav.step(now, PoseEstimate(now, np.zeros(3)), None)
    assert (command.mode, command.reason, command.level) == (Mode.STOPPED, Reason.OBSTACLES_LOST,
                                                             Level.ERROR)
    assert command.controller_ran
    disc = command.controller_obstacles[0]
    # 0.1 + 0.5 m/s * 1.6 s = 0.9 m round (0.6, 0): the robot at 0.6 m is inside; it backs off
    assert (disc.x, disc.y, disc.vx) == (0.6, 0.0, 0.0) and disc.radius == pytest.approx(0.9)
    assert command.twist[0] < -0.01


class FailingOnce:
    """The real controller, except that its next step raises (a bug in a step, as in issue 18)."""

    def __init__(self, controller):
        self.inner, self.fail = controller, True

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def step(self, *args, **kwargs):
        if self.fail:
            self.fail = False
            raise RuntimeError('injected failure')
        return self.inner.step(*args, **kwargs)


def test_a_failed_step_holds_through_the_fallback_search_and_keeps_running(controller):
    make(controller)
    nav = Navigator(FailingOnce(controller), navigator_settings(path_layer={'enabled': False}))
    # the robot inside a post's safety circle: standing still violates the barrier; the
    # search's escape moves it away
    near = post(0.3, 0.0)
    command = nav.step(0.0, PoseEstimate(0.0, np.zeros(3)), ObstacleReport(0.0, 0.0, [near]))
    assert (command.mode, command.reason, command.level) == (Mode.STOPPED, Reason.STEP_FAILED,
                                                             Level.ERROR)
    assert 'injected failure' in command.text and 'fallback search: escape' in command.text
    assert command.twist[0] < -0.01 and nav.counts['errors'] == 1
    command = nav.step(0.1, PoseEstimate(0.1, np.zeros(3)), ObstacleReport(0.1, 0.1, [near]))
    assert command.mode == Mode.IDLE and command.controller_ran   # running again


def test_translation_safe_for_every_heading_of_the_cone_by_hand(controller):
    s = controller.settings
    reach = s.robot_radius + s.d_safe + 0.1
    at_edge = [post(reach, 0.0)]     # the robot on the safety circle: h = 0, so h+ >= 0
    sideways = np.array([0.0, 0.2])  # world +y at heading 0: tangential, h+ = (0.02)^2 > 0
    assert translation_safe(np.zeros(3), sideways, 0.0, at_edge, s, s.gamma)
    # a cone of +-1 rad: its worst heading turns the step 1 rad toward the post:
    # h+ = (reach - 0.02 sin 1)^2 + (0.02 cos 1)^2 - reach^2 < 0
    assert not translation_safe(np.zeros(3), sideways, 1.0, at_edge, s, s.gamma)
    away = np.array([-0.2, 0.0])     # straight away: safe for every heading within 90 deg
    assert translation_safe(np.zeros(3), away, 0.5 * math.pi - 1e-6, at_edge, s, s.gamma)
    assert not translation_safe(np.zeros(3), away, 0.5 * math.pi + 0.1, at_edge, s, s.gamma)
    # the arena (x_max 2.5): 0.02 m from the wall, a step of 0.026 m can cross it at +-60 deg
    wall = np.array([2.48, 1.0, 0.0])
    assert translation_safe(wall, np.array([0.0, 0.26]), 1.0, [], s, s.gamma) is False
    assert translation_safe(wall, np.array([0.0, 0.26]), 0.5, [], s, s.gamma)   # 0.013 < 0.02


def test_an_uncertain_heading_keeps_only_rotation_when_no_translation_is_safe(controller):
    inside = [post(0.3, 0.0)]
    nav = make(controller)
    command, _, _ = drive(nav, np.zeros(3), 0.0, 1, inside)
    assert command.reason == Reason.NO_GOAL and command.twist[0] < -0.01   # heading known
    nav = make(controller)
    command, _, _ = drive(nav, np.zeros(3), 0.0, 1, inside, yaw_std=1.0)
    # a cone of +-pi: every translation approaches the post for some heading
    assert command.controller_ran and command.twist[0] == 0.0 == command.twist[1]
    assert 'translation x0' in command.text and nav.counts['cone_limited'] == 1


# -- silent obstacles (issue 18 part 3) -----------------------------------------------------------

def test_an_obstacle_silent_beyond_the_timeout_holds_until_it_reports_again(controller):
    nav, state = driving_to_goal(controller)
    timeout = nav.options.silent_obstacle_timeout_s
    # 1 m away, r = 0.3, growing at 0.5 m/s: 1.0 - (0.235 + 0.03 + 0.3) - (0.26 + 0.5) * 1 s
    # (N Ts) < 0: it can reach the robot within the horizon
    disc = ObstacleState(x=0.8, y=0.6, radius=0.3, id=11, is_static=False, velocity_std=0.5,
                         age=timeout - 0.05)
    # far away, 3.39 - 0.565 - 0.76 > 0: silent for long, but no hold for it
    far = ObstacleState(x=2.4, y=2.4, radius=0.3, id=12, is_static=False, velocity_std=0.5,
                        age=timeout + 5.0)
    command = nav.step(0.2, PoseEstimate(0.2, state), ObstacleReport(0.2, 0.2, [disc, far]))
    assert command.reason == Reason.NONE            # not yet; 12 out of reach
    # 0.1 s later, the same report: the fix is timeout + 0.05 s old
    command = nav.step(0.3, PoseEstimate(0.3, state), None)
    assert (command.reason, command.level) == (Reason.OBSTACLE_SILENT, Level.WARN)
    assert 'no fix of obstacle 11 for %.1f s' % (timeout + 0.05) in command.text
    assert command.controller_ran and command.reason.action == Action.HOLD
    fixed = ObstacleState(x=0.8, y=0.6, radius=0.1, id=11, is_static=False, age=0.05)
    command = nav.step(0.4, PoseEstimate(0.4, state), ObstacleReport(0.4, 0.4, [fixed]))
    assert command.reason == Reason.NONE and command.mode == Mode.SETPOINT


def test_a_mover_silent_outside_the_arena_left_the_room_a_still_disc_no_hold(controller):
    nav, state = driving_to_goal(controller)
    timeout = nav.options.silent_obstacle_timeout_s
    # Reporting at (0.3, -0.6), 0.1 m beyond the arena's bottom edge (-0.5), radius 0.1 m ...
    walker = ObstacleState(x=0.3, y=-0.6, vx=0.0, vy=-0.2, radius=0.1, id=11, is_static=False,
                           age=0.1)
    nav.step(0.2, PoseEstimate(0.2, state), ObstacleReport(0.2, 0.2, [walker]))
    # ... then silent there for long: the tracker reports it grown by 0.8 m, growing on.
    silent = ObstacleState(x=0.3, y=-0.6, radius=0.9, id=11, is_static=False, velocity_std=0.5,
                           age=timeout + 1.0)
    command = nav.step(0.3, PoseEstimate(0.3, state), ObstacleReport(0.3, 0.3, [silent]))
    assert command.reason == Reason.NONE and command.mode == Mode.SETPOINT   # no hold
    (disc,) = nav.known_obstacles(0.3, grown=False)
    assert (disc.x, disc.y, disc.radius, disc.velocity_std, disc.vx) == (0.3, -0.6, 0.1, 0.0, 0.0)
    # The same inside the arena: grown as reported, and a hold (it can reach the robot).
    inside = ObstacleState(x=0.3, y=0.4, radius=0.9, id=12, is_static=False, velocity_std=0.5,
                           age=timeout + 1.0)
    nav.step(0.4, PoseEstimate(0.4, state), ObstacleReport(0.4, 0.4, [dataclasses.replace(
        inside, radius=0.1, velocity_std=0.0, age=0.1)]))
    command = nav.step(0.5, PoseEstimate(0.5, state), ObstacleReport(0.5, 0.5, [inside]))
    assert command.reason == Reason.OBSTACLE_SILENT
    assert nav.known_obstacles(0.5, grown=False)[0].radius == 0.9


def test_a_configured_hedgehog_that_never_reported_holds_unless_opted_out(controller):
    for required, expected in ((True, Reason.OBSTACLES_UNSEEN), (False, Reason.NONE)):
        nav = make(controller, require_every_obstacle_seen=required)
        drive(nav, np.zeros(3), 0.0, 1)
        nav.submit_goal(0.1, (1.5, 0.0, 0.0))
        command = nav.step(0.2, PoseEstimate(0.2, np.zeros(3)),
                           ObstacleReport(0.2, 0.2, [], never_reported=[12]))
        assert command.reason == expected
        if required:
            assert 'never reported: 12' in command.text and command.controller_ran


def test_an_obstacle_the_slots_leave_out_still_binds_the_command(controller):
    # Boxed in by four posts with three QP slots: the threat ranking leaves out the farthest,
    # the one ahead on the way to the goal (2 mm farther than the others). The navigator hands it
    # to the controller as a further known obstacle, so the command keeps its one-step D-CBF
    # (h(x1) >= (1 - gamma) h(x0), by hand) instead of driving into it as the QP alone would.
    nav, state = driving_to_goal(controller)
    s = controller.settings
    gap = s.robot_radius + s.d_safe + 0.1 + 0.01
    posts = [post(-gap, 0.0, id=1001), post(0.0, gap, id=1002), post(0.0, -gap, id=1003),
             post(gap + 0.002, 0.0, id=1004)]
    slots = nav.controller_obstacles(state, posts)
    assert [p.id for p in slots] == [1001, 1002, 1003]
    command, _, _ = drive(nav, state, 0.1, 1, posts)
    x1 = step_kinematics(state, command.twist, TS)
    for p in posts:
        radius = s.robot_radius + s.d_safe + p.radius
        h0 = (state[0] - p.x) ** 2 + (state[1] - p.y) ** 2 - radius ** 2
        h1 = (x1[0] - p.x) ** 2 + (x1[1] - p.y) ** 2 - radius ** 2
        assert h1 >= (1.0 - s.gamma) * h0 - s.cbf_tolerance, p.id
    blind = MpcController(s)
    u = blind.step(state, np.tile([1.5, 0.0, 0.0], (s.N + 1, 1)), slots).u
    assert u[0] > 0.05    # the QP alone would drive at the post it does not see


def test_qp_overruns_are_counted_and_reported():
    # A time limit no solve can meet: after the first (cold, nothing to fall back to) step every
    # step overruns, applies the shifted plan, and the navigator counts each one.
    controller = MpcController(ControllerSettings(N=10, max_obstacles=3, qp_time_limit=1e-9))
    nav, state = driving_to_goal(controller)
    command, _, _ = drive(nav, state, 0.1, 4)
    assert command.result.overrun and command.safety == 'fallback-plan'
    assert nav.counts['overruns'] == 3   # the goal's first step is cold (reset), then 3
