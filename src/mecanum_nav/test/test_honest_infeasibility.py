"""Honest infeasibility (issue 18, part 2): when the plan needs slack on the applied step the
least-violation search runs, whichever of its input and the plan's violates the applied step less
is applied, such a step is labelled 'unsafe' (diagnostics ERROR, RViz red, metrics, campaigns),
the SCP keeps the iterate with the least applied-step slack and a homotopy alternative never
replaces the plan with more applied-step violation. Real CasADi solves; expectations recomputed
from the barrier definition by hand."""
import math

import numpy as np
import pytest

from mecanum_nav import homotopy, markers
from mecanum_nav.controller.mpc import (MpcController, fallback_candidates,
                                        least_violation_search, still_rows)
from mecanum_nav.controller.qp import ScpIterate
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.model import step_kinematics
from mecanum_nav.navigation.modes import SAFETY_LEVELS, Level
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.runlog import RunLog, compute_metrics
from mecanum_nav.scenario import scenario_from_dict

INFLATION = 0.235 + 0.03      # robot radius + d_safe of the shipped settings [m]


def rows_of(*obstacles):
    return np.array([(o.x, o.y, o.vx, o.vy, o.radius, 1.0, o.velocity_std) for o in obstacles],
                    dtype=float).reshape(-1, 7)


def applied_violation(state, u, obstacles, gamma, Ts=0.1):
    """max_j max(0, (1 - gamma) h_j(x_0) - h_j(x_1)) from the definitions (paper eq. 15)."""
    x1 = step_kinematics(state, u, Ts)
    worst = 0.0
    for o in obstacles:
        radius = INFLATION + o.radius
        h0 = (state[0] - o.x) ** 2 + (state[1] - o.y) ** 2 - radius ** 2
        h1 = (x1[0] - o.x - Ts * o.vx) ** 2 + (x1[1] - o.y - Ts * o.vy) ** 2 - radius ** 2
        worst = max(worst, (1.0 - gamma) * h0 - h1)
    return worst


def test_a_fast_obstacle_at_a_parked_robot_is_labelled_unsafe_with_the_least_violation():
    # The case: a parked robot, a 0.2 m obstacle arriving at 1.5 m/s. Nothing the robot
    # (0.26 m/s) can do satisfies h(x_1) >= 0.9 h(x_0): the step is 'unsafe', the search ran, and
    # the applied input violates no more than the best the search found.
    s = ControllerSettings()
    controller = MpcController(s)
    state = np.array([1.0, 1.0, 0.0])
    ref = np.tile(state, (s.N + 1, 1))
    for _ in range(3):
        controller.step(state, ref, [])
    obstacle = ObstacleState(1.0 + 0.2 + INFLATION + 0.08, 1.0, vx=-1.5, radius=0.2,
                             is_static=False)
    result = controller.step(state, ref, [obstacle])
    assert result.safety == 'unsafe'
    assert SAFETY_LEVELS[result.safety] == Level.ERROR
    assert result.search_violation is not None and result.search_violation > 0.0
    assert result.violation <= result.search_violation + 1e-12
    # Recomputed by hand for the applied input: equal to the reported violation, and no
    # candidate of the search does better.
    by_hand = applied_violation(state, result.u, [obstacle], s.gamma)
    assert by_hand == pytest.approx(result.violation, rel=1e-6, abs=1e-9)
    best = min(applied_violation(state, u, [obstacle], s.gamma)
               for u in fallback_candidates(state, rows_of(obstacle), s.validate()))
    assert result.violation <= best + 1e-9
    # It moves away from the obstacle (to -x), at the speed it has.
    assert step_kinematics(state, result.u, s.Ts)[0] < state[0] - 0.01


def test_search_ranks_the_applied_step_first_then_the_arena_then_the_held_steps():
    s = ControllerSettings().validate()
    state = np.array([1.0, 1.0, 0.0])
    obstacle = ObstacleState(1.0 + INFLATION + 0.1 + 0.02, 1.0, vx=-0.6, radius=0.1,
                             is_static=False)
    outcome = least_violation_search(state, rows_of(obstacle), s, s.gamma)
    candidates = fallback_candidates(state, rows_of(obstacle), s)
    violations = [applied_violation(state, u, [obstacle], s.gamma) for u in candidates]
    least = min(v if v > s.cbf_tolerance else 0.0 for v in violations)
    assert outcome.violation == pytest.approx(least, abs=1e-12)
    # Among the equally good ones it took the one whose held steps violate least.
    assert outcome.kind == ('unsafe' if least > 0 else 'escape')


def test_an_obstacle_beats_the_arena_bound():
    # Robot 1 cm inside the arena's x_max edge, an obstacle closing from -x at 0.2 m/s: every
    # input that keeps the robot inside violates the barrier now, leaving the arena does not.
    # The arena is a marked area, the obstacle a person: the search leaves the arena.
    s = ControllerSettings().validate()
    x_max = s.arena[1]
    state = np.array([x_max - 0.01, 1.0, 0.0])
    obstacle = ObstacleState(state[0] - (INFLATION + 0.1 + 0.005), 1.0, vx=0.2, radius=0.1,
                             is_static=False)
    outcome = least_violation_search(state, rows_of(obstacle), s, s.gamma)
    assert outcome.violation == 0.0
    assert outcome.arena > 0.0
    assert applied_violation(state, outcome.u, [obstacle], s.gamma) <= s.cbf_tolerance
    # Standing still or sliding along the edge would violate it.
    assert applied_violation(state, np.zeros(3), [obstacle], s.gamma) > s.cbf_tolerance


def test_the_search_counts_every_obstacle_row_it_is_given():
    # Two posts above and below leave +-x free; a fast obstacle from +x makes every candidate
    # violate: the search reports the least violation over all three, never 0.
    s = ControllerSettings(max_obstacles=2).validate()
    state = np.array([1.0, 1.0, 0.0])
    posts = [ObstacleState(1.0, 1.0 + INFLATION + 0.3, radius=0.05),
             ObstacleState(1.0, 1.0 - INFLATION - 0.3, radius=0.05)]
    fast = ObstacleState(1.0 + INFLATION + 0.1 + 0.1, 1.0, vx=-2.0, radius=0.1, is_static=False)
    outcome = least_violation_search(state, rows_of(*posts, fast), s, s.gamma)
    candidates = fallback_candidates(state, rows_of(*posts, fast), s)
    # the posts stand still: only candidates that keep their barriers count (next test)
    clear = [u for u in candidates
             if applied_violation(state, u, posts, s.gamma) <= s.cbf_tolerance]
    least = min(applied_violation(state, u, posts + [fast], s.gamma) for u in clear)
    assert outcome.kind == 'unsafe' and outcome.violation == pytest.approx(least, rel=1e-6)
    assert least > 0.0
    assert least_violation_search(state, rows_of(*posts), s, s.gamma).violation == 0.0


def contact_violation(state, u, post, gamma, Ts=0.1):
    """(1 - gamma) h(x_0) - h(x_1), at least 0, of the post's physical circle (robot radius +
    post radius, no d_safe), by hand."""
    x1 = step_kinematics(state, u, Ts)
    radius = 0.235 + post.radius
    h0 = (state[0] - post.x) ** 2 + (state[1] - post.y) ** 2 - radius ** 2
    h1 = (x1[0] - post.x) ** 2 + (x1[1] - post.y) ** 2 - radius ** 2
    return max((1.0 - gamma) * h0 - h1, 0.0)


def test_a_mover_never_pushes_the_robot_into_an_obstacle_that_stands_still():
    # A post 2 cm outside the safety circle at -x, a mover closing from +x at 0.5 m/s with an
    # uncertain velocity (a growing disc). Away from the mover is into the post. Standing still
    # keeps the post's contact barrier (its physical circle: h(x_1) = h(x_0) >= 0.9 h(x_0)), and
    # every input the search takes must too: the mover's violation is minimised among those only,
    # and reported (unsafe). The post's d_safe margin may give way (the person may not).
    s = ControllerSettings().validate()
    state = np.array([1.0, 1.0, 0.0])
    post = ObstacleState(1.0 - (INFLATION + 0.1 + 0.02), 1.0, radius=0.1)
    mover = ObstacleState(1.0 + INFLATION + 0.1 + 0.03, 1.0, vx=-0.5, radius=0.1,
                          is_static=False, velocity_std=0.2)
    rows = rows_of(post, mover)
    assert list(still_rows(rows)) == [True, False]
    outcome = least_violation_search(state, rows, s, s.gamma)
    assert outcome.still_violation == 0.0
    assert contact_violation(state, outcome.u, post, s.gamma) <= s.cbf_tolerance
    candidates = fallback_candidates(state, rows, s)
    clear = [u for u in candidates if contact_violation(state, u, post, s.gamma) <= s.cbf_tolerance]
    assert len(clear) < len(candidates)          # some candidates do drive into the post
    # the mover's violation is recomputed without its growing radius here, so compare through
    # the search itself: the pick is the least violating of the candidates clear of the post
    alone = [least_violation_search(state, rows, s, s.gamma, inputs=u[None]) for u in clear]
    assert outcome.violation == pytest.approx(min(o.violation for o in alone), abs=1e-12)
    assert outcome.kind == 'unsafe' and outcome.violation > 0.0
    # without the post, the robot would have fled straight towards where it stands
    free = least_violation_search(state, rows_of(mover), s, s.gamma)
    assert applied_violation(state, free.u, [post], s.gamma) > s.cbf_tolerance
    assert free.violation < outcome.violation
    # ... and it does not stand still for the person either: it gives up part of the post's
    # d_safe (the post's d_safe barrier is violated, its contact barrier is not) to violate the
    # mover's less than standing still would
    still = least_violation_search(state, rows, s, s.gamma, inputs=np.zeros((1, 3)))
    assert outcome.violation < still.violation
    assert applied_violation(state, outcome.u, [post], s.gamma) > s.cbf_tolerance


def test_turning_candidates_are_in_the_search():
    s = ControllerSettings().validate()
    U = fallback_candidates(np.zeros(3), np.zeros((0, 7)), s)
    omega = s.input_bounds[2]
    assert np.any(U[:, 2] > 0.25 * omega) and np.any(U[:, 2] < -0.25 * omega)
    # every candidate is inside the input set (fit_inputs leaves it unchanged)
    np.testing.assert_allclose(s.fit_inputs(U), U)


def test_scp_keeps_the_iterate_with_least_applied_step_slack():
    def iterate(slack_now, violation, merit):
        residual = np.array([[-slack_now - 1e-4 if slack_now else 1.0]])
        return ScpIterate(U=np.zeros((1, 3)), slack=np.zeros(1), decay=None, arena_slack=0.0,
                          X=np.zeros((2, 3)), residual=residual, barrier=np.zeros((2, 1)),
                          violation=violation, step=0.0, merit=merit, tracking_cost=merit,
                          tolerance=1e-4)
    # A: "feasible up to its own slack" but needs 0.05 m^2 on the applied step;
    # B: violates beyond its slack later in the horizon, nothing on the applied step.
    a, b = iterate(0.05, 0.0, 1.0), iterate(0.0, 0.02, 5.0)
    assert a.feasible and not b.feasible
    assert min([a, b], key=ScpIterate.ranking) is b


def test_an_alternative_with_more_applied_violation_is_never_adopted():
    main = homotopy.Candidate('left 1', False, 10.0, None, (('left', 1),), violation=0.01)
    cheaper_but_worse = homotopy.Candidate('right 1', False, 1.0, None, (('right', 1),),
                                           violation=0.02)
    assert homotopy.choose([main, cheaper_but_worse], None, 0.2) is main
    better = homotopy.Candidate('right 1', False, 50.0, None, (('right', 1),), violation=0.001)
    assert homotopy.choose([main, better], (('left', 1),), 0.2) is better
    feasible = homotopy.Candidate('wait', True, 100.0, None, (), violation=0.0)
    assert homotopy.choose([main, cheaper_but_worse, feasible], None, 0.2) is feasible


def test_unsafe_turns_the_footprint_and_the_status_text_red():
    assert markers.safety_colours('unsafe') == (markers.VIOLATED, markers.VIOLATED)
    assert markers.safety_colours('none') == ('footprint', 'text')
    assert markers.safety_colours('fallback-stop') == ('footprint', 'text')


def _log(x, safety, obstacle=(1.0, 0.0, 0.1), substep=None):
    rows = len(x)
    return RunLog(t=np.arange(rows) * 0.1, x=np.array(x, dtype=float), u=np.zeros((rows, 3)),
                  x_ref=np.zeros((rows, 3)), obstacles=np.tile(obstacle, (rows, 1, 1)),
                  robot_radius=0.235, d_safe=0.03, safety=safety, substep_clearance=substep)


def test_metrics_count_unsafe_steps_and_collisions_not_labelled_unsafe():
    scenario = scenario_from_dict({'name': 'm', 'start': [0, 0, 0], 'goal': [0.5, 0, 0],
                                   'duration': 1.0})
    # Post r = 0.1 at (1, 0): clearance 1 - x - 0.335; contact from x > 0.665 (rows 2, 3).
    x = [[0.0, 0, 0], [0.5, 0, 0], [0.7, 0, 0], [0.7, 0, 0]]
    metrics = compute_metrics(_log(x, ['none', 'unsafe', 'none', 'none']), scenario)
    # The pose of row 2 is in contact: the command in effect was row 1's, labelled unsafe.
    assert metrics['collisions'] == 1 and metrics['unlabelled_collisions'] == 0
    assert metrics['unsafe_steps'] == 1
    metrics = compute_metrics(_log(x, ['none', 'none', 'unsafe', 'none']), scenario)
    assert metrics['collisions'] == 1 and metrics['unlabelled_collisions'] == 1
    # Contact during the sub-steps after row 1 (its pose is clear): row 1's command.
    x = [[0.0, 0, 0], [0.5, 0, 0], [0.5, 0, 0]]
    substep = [[np.nan], [-0.01], [np.nan]]
    metrics = compute_metrics(_log(x, ['unsafe', 'none', 'none'], substep=substep), scenario)
    assert metrics['collisions'] == 1 and metrics['unlabelled_collisions'] == 1
    metrics = compute_metrics(_log(x, ['none', 'unsafe', 'none'], substep=substep), scenario)
    assert metrics['unlabelled_collisions'] == 0


def test_run_log_keeps_safety_through_npz(tmp_path):
    log = _log([[0.0, 0, 0], [0.1, 0, 0]], ['unsafe', None])
    log.save_npz(str(tmp_path / 'log.npz'))
    assert RunLog.load_npz(str(tmp_path / 'log.npz')).safety == ['unsafe', None]


def test_among_equally_safe_inputs_the_search_keeps_closest_to_what_the_plan_wanted():
    # Nothing near: every candidate is safe; with the plan's input given, the search changes it
    # as little as it can (the candidate nearest to it), without it the slowest (zero).
    s = ControllerSettings().validate()
    state = np.array([1.0, 1.0, 0.0])
    wanted = np.array([0.2, 0.05, 0.0])
    candidates = fallback_candidates(state, np.zeros((0, 7)), s)
    nearest = candidates[np.argmin(np.linalg.norm(candidates - wanted, axis=1))]
    outcome = least_violation_search(state, np.zeros((0, 7)), s, s.gamma, wanted=wanted)
    np.testing.assert_allclose(outcome.u, nearest)
    assert outcome.kind == 'escape' and outcome.violation == 0.0
    # 22.5 deg at full speed: (0.26 cos 22.5, 0.26 sin 22.5) = (0.2402, 0.0995)
    np.testing.assert_allclose(nearest, [0.2402, 0.0995, 0.0], atol=1e-4)
    plain = least_violation_search(state, np.zeros((0, 7)), s, s.gamma)
    np.testing.assert_array_equal(plain.u, 0.0)
    assert plain.kind == 'stop'


def test_outside_a_corner_a_step_back_along_one_wall_counts():
    # 0.3 m beyond both walls of the (x_min, y_min) corner: the distance to the arena is
    # hypot(0.3, 0.3) = 0.424 m; driving +x alone for one step (0.026 m) brings it to
    # hypot(0.274, 0.3) = 0.406 m, so the arena term ranks it above standing still.
    s = ControllerSettings().validate()
    x_min, _, y_min, _ = s.arena
    state = np.array([x_min - 0.3, y_min - 0.3, 0.0])
    outcome = least_violation_search(state, np.zeros((0, 7)), s, s.gamma,
                                     inputs=[[0.0, 0.0, 0.0], [0.26, 0.0, 0.0]])
    np.testing.assert_allclose(outcome.u, [0.26, 0.0, 0.0])
    assert outcome.arena == pytest.approx(math.hypot(0.274, 0.3), abs=1e-6)


def test_an_obstacle_outside_the_slots_still_stops_the_applied_step():
    # One QP slot, taken by a far post; a second post right ahead is only a "more" obstacle (as
    # the navigator passes the ones its threat ranking leaves out). The QP does not see it and
    # drives on at full speed; the applied-step check does, the search runs and the applied input
    # keeps that post's one-step D-CBF (paper eq. 15, by hand), labelled as the search's pick.
    s = ControllerSettings(max_obstacles=1)
    state = np.array([1.0, 1.0, 0.0])
    ref = np.tile([2.0, 1.0, 0.0], (s.N + 1, 1))
    far = ObstacleState(-0.3, 2.3, radius=0.05)
    ahead = ObstacleState(1.0 + INFLATION + 0.1 + 0.01, 1.0, radius=0.1)
    blind = MpcController(s).step(state, ref, [far])
    assert blind.u[0] > 0.2 and applied_violation(state, blind.u, [ahead], s.gamma) > 1e-3
    result = MpcController(s).step(state, ref, [far], more_obstacles=[ahead])
    assert result.search_violation == 0.0 and result.violation == 0.0
    assert result.fallback is not None and result.safety == 'fallback-stop'
    assert applied_violation(state, result.u, [ahead], s.gamma) <= s.cbf_tolerance
    assert result.slack.shape == (1,)          # per-obstacle fields: the slot obstacles only


def test_a_bad_more_obstacle_is_named():
    controller = MpcController(ControllerSettings())
    state = np.zeros(3)
    with pytest.raises(ValueError, match=r'more_obstacles\[1\]\.vx must be a finite number'):
        controller.step(state, state, [], more_obstacles=[ObstacleState(1.0, 1.0),
                                                          ObstacleState(2.0, 1.0, vx=math.nan)])
