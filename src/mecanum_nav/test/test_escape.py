"""Escape with foresight (mecanum_nav.escape, issue 18 part 1): the trigger, the direction by the
room it leaves, the arena-vs-obstacle priority, the controller hook and one closed loop that
collides without it. Expectations computed by hand in each docstring (robot radius 0.235 m,
d_safe 0.03 m, v_max 0.26 m/s per body axis, Ts 0.1 s, lookahead 3.5 s = 35 steps)."""
import dataclasses
import math

import numpy as np
import pytest

from mecanum_nav.controller.mpc import ESCAPE_HOLD_S, MpcController
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.escape import EscapePlanner, better, capture, fan_paths, obstacle_paths, \
    safety_radii
from mecanum_nav.model import rollout
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.offline.simulator import ClosedLoopSimulator
from mecanum_nav.runlog import compute_metrics
from mecanum_nav.scenario import scenario_from_dict

SETTINGS = ControllerSettings(robot_radius=0.235).validate()
STILL = np.zeros((SETTINGS.N, 3))


def row(x, y, vx, vy, radius, velocity_std=0.0):
    return [x, y, vx, vy, radius, 1.0, velocity_std]


def test_cornered_robot_escapes_along_the_free_wall_not_into_the_corner():
    """Robot at (2.4, 2.4), 0.1 m from both walls of the arena's top-right corner; an obstacle
    (radius 0.15: safety radius 0.415 m) at (1.6, 1.6) drives at (0.18, 0.18) m/s (0.255 m/s,
    slower than the robot) into the corner. Standing still: the diagonal gap sqrt(2)
    (0.8 - 0.18 t) falls below 0.415 - 0.005 at t > 2.81 s -> captured at 2.9 s, inside the
    3.5 s lookahead: triggered. Into the corner (stuck at (2.5, 2.5) after 0.4 s):
    sqrt(2) (0.9 - 0.18 t) < 0.41 at t > 3.39 s -> captured at 3.4 s. Along the top wall to the
    left the robot outruns the obstacle's x (0.26 vs 0.18 m/s): never captured."""
    planner = EscapePlanner()
    state = np.array([2.4, 2.4, 0.0])
    rows = np.array([row(1.6, 1.6, 0.18, 0.18, 0.15)])
    escape = planner.plan(state, STILL, rows, SETTINGS)
    assert escape.triggered
    assert escape.plan_capture_s == pytest.approx(2.9)
    # The corner direction is captured at 3.4 s (hand-computed above).
    steps = planner.lookahead_steps(SETTINGS)
    world, paths = fan_paths(state, SETTINGS, steps)
    corner = int(np.argmax(world @ np.array([1.0, 1.0]) / math.sqrt(2.0)))
    t, _ = capture(paths[0], obstacle_paths(rows, SETTINGS.Ts, steps),
                   safety_radii(rows, SETTINGS, steps), SETTINGS.Ts)
    assert t[corner] == pytest.approx(3.4)
    # The escape: free for the whole lookahead, along a wall (one axis dominates), away from
    # the corner, inside the arena.
    assert escape.capture_s == pytest.approx(3.5)
    d = escape.direction
    assert d @ np.array([1.0, 1.0]) < 0.0
    assert max(abs(d[0]), abs(d[1])) > 0.9
    assert not escape.leaves_arena
    # Its warm start: in the input set, rolled out along the wall, away from the corner.
    U = escape.U
    assert U.shape == (SETTINGS.N, 3)
    assert np.allclose(SETTINGS.fit_inputs(U), U)
    end = rollout(state, U, SETTINGS.Ts)[-1]
    assert end[0] + end[1] < state[0] + state[1] - 0.3
    x_min, x_max, y_min, y_max = SETTINGS.arena
    assert x_min - 1e-9 <= end[0] <= x_max + 1e-9 and y_min - 1e-9 <= end[1] <= y_max + 1e-9


def test_open_room_does_not_trigger():
    """Robot at (1, 1) standing; an obstacle at (0, 2.4) crossing at 0.1 m/s along x: its
    distance to the robot never falls below 1.4 m, far beyond its 0.365 m safety radius."""
    escape = EscapePlanner().plan(np.array([1.0, 1.0, 0.0]), STILL,
                                  np.array([row(0.0, 2.4, 0.1, 0.0, 0.1)]), SETTINGS)
    assert not escape.triggered and escape.U is None
    assert escape.plan_capture_s == pytest.approx(3.5)


def test_slow_walker_onto_a_parked_robot_in_open_room_does_not_trigger():
    """Robot parked at (1, 1); an obstacle (safety radius 0.365 m) walks at it along y = 1 from
    x = 1.6 at 0.1 m/s: standing still, 0.6 - 0.1 t < 0.36 at t > 2.4 s -> captured at 2.5 s.
    But straight away from it (-x, 0.26 m/s, 1.5 m of arena behind) the robot outruns it: the
    MPC's own yield suffices, not cornered."""
    escape = EscapePlanner().plan(np.array([1.0, 1.0, 0.0]), STILL,
                                  np.array([row(1.6, 1.0, -0.1, 0.0, 0.1)]), SETTINGS)
    assert escape.plan_capture_s == pytest.approx(2.5)
    assert not escape.triggered and escape.U is None


def test_static_obstacle_does_not_trigger_but_takes_room():
    """A static obstacle 0.01 m outside the robot's safety circle (centre 0.375 m away): not a
    closing obstacle, no trigger."""
    escape = EscapePlanner().plan(np.array([1.0, 1.0, 0.0]), STILL,
                                  np.array([row(1.375, 1.0, 0.0, 0.0, 0.1)]), SETTINGS)
    assert not escape.triggered


@pytest.mark.parametrize('y_max, leaves', [(1.35, False), (1.30, True)])
def test_arena_bound_gives_way_to_contact_not_to_the_margin(y_max, leaves):
    """The robot at (1, 1) in a small arena x in [0.9, 1.1], y in [0.9, y_max]; an obstacle
    (radius 0.1: safety radius 0.365 m, contact 0.335 m) walks along y = 1 at 0.2 m/s from
    x = 0.4: standing still, 0.6 - 0.2 t < 0.36 at t > 1.2 s -> captured at 1.2 s. The best
    inside escape is the arena's top corner, 0.1 m up to x = 1.1, y_max from the obstacle's
    line: y_max = 1.35 keeps 0.35 m > 0.335 (the margin is violated, no contact): the robot
    stays inside (a painted line beats d_safe); y_max = 1.30 leaves 0.30 m < 0.335 (contact):
    it leaves the arena (a person beats a painted line), up, free for the lookahead (at 0.26 m/s
    up it is 0.31 m off the line when the obstacle arrives at x = 1 at 3 s)."""
    settings = SETTINGS.replace(arena=(0.9, 1.1, 0.9, y_max))
    escape = EscapePlanner().plan(np.array([1.0, 1.0, 0.0]), STILL,
                                  np.array([row(0.4, 1.0, 0.2, 0.0, 0.1)]), settings)
    assert escape.triggered and escape.plan_capture_s == pytest.approx(1.2)
    assert escape.U is not None
    assert escape.leaves_arena == leaves
    assert escape.direction[1] > 0.3       # away from the obstacle's line, up
    if leaves:
        assert escape.capture_s == pytest.approx(3.5)
        assert escape.room_m > 0.0
    else:
        assert escape.capture_s < 3.5
        assert escape.room_m == pytest.approx(0.35 - 0.365, abs=0.002)


def test_better_compares_capture_buckets_then_room():
    """0.5 s buckets: 0.1 s and 0.4 s are the same emergency (room decides, by 2 cm), 1.0 s is
    a later one."""
    assert better((1.0, -0.3), (0.4, 0.0))
    assert not better((0.4, 0.0), (1.0, -0.3))
    assert better((0.1, -0.05), (0.4, -0.08))
    assert not better((0.1, -0.07), (0.4, -0.08))


def test_direction_is_kept_while_nearly_as_good():
    """The symmetric corner: going left along the top wall and down along the right wall are
    mirror images (the same times and room); the direction chosen first is kept."""
    planner = EscapePlanner()
    state = np.array([2.4, 2.4, 0.0])
    rows = np.array([row(1.6, 1.6, 0.18, 0.18, 0.15)])
    first = planner.plan(state, STILL, rows, SETTINGS).direction
    for _ in range(3):
        assert np.allclose(planner.plan(state, STILL, rows, SETTINGS).direction, first)


def _corner_obstacle():
    return [ObstacleState(x=1.6, y=1.6, vx=0.18, vy=0.18, radius=0.15, id=11, is_static=False)]


@pytest.mark.parametrize('candidates', [1, 3])
def test_controller_applies_the_escape_when_cornered(candidates):
    """The corner of the first test through MpcController (set-point at the robot: the plan
    holds): one candidate seeds the main solve, three add the escape as a candidate of its
    own; either way the applied step is the escape, away from the corner."""
    controller = MpcController(SETTINGS.replace(homotopy_candidates=candidates))
    state = np.array([2.4, 2.4, 0.0])
    result = controller.step(state, state, _corner_obstacle())
    assert result.escape and controller.escapes == 1
    if candidates > 1:
        assert result.candidates[-1][0] == 'escape' and result.topology == 'escape'
    end = result.X[-1]
    assert end[0] + end[1] < state[0] + state[1] - 0.1


def test_after_an_escape_the_controller_keeps_its_course_for_the_hold():
    """Three candidates, the corner of the first test: the escape is applied, and for
    ESCAPE_HOLD_S the homotopy keeps the plan warm-started from it (homotopy.choose keep_first):
    each following step applies the first candidate while it is feasible, then the hold ends."""
    controller = MpcController(SETTINGS.replace(homotopy_candidates=3))
    state = np.array([2.4, 2.4, 0.0])
    obstacle = _corner_obstacle()[0]
    result = controller.step(state, state, [obstacle])
    assert result.escape
    hold = int(round(ESCAPE_HOLD_S / SETTINGS.Ts))
    assert controller._escape_hold == hold
    kept = 0
    for k in range(1, hold + 3):
        state = result.X[1]
        moved = dataclasses.replace(obstacle, x=obstacle.x + k * SETTINGS.Ts * obstacle.vx,
                                    y=obstacle.y + k * SETTINGS.Ts * obstacle.vy)
        result = controller.step(state, state, [moved])
        if result.escape:
            continue
        if controller._escape_hold > 0 and result.candidates and result.candidates[0][2]:
            assert result.topology == result.candidates[0][0], (k, result.candidates)
            kept += 1
    assert kept >= 1
    # without a threat the hold runs out, one step at a time
    for _ in range(hold):
        before = controller._escape_hold
        controller.step(state, state, [])
        assert controller._escape_hold == max(before - 1, 0)
    assert controller._escape_hold == 0


def test_controller_without_a_threat_does_not_escape():
    """Open room (the second test's obstacle): no escape, the count stays 0; with
    escape_lookahead_s = 0 nothing is ever evaluated."""
    obstacles = [ObstacleState(x=0.0, y=2.4, vx=0.1, radius=0.1, id=11, is_static=False)]
    for settings in (SETTINGS, SETTINGS.replace(escape_lookahead_s=0.0)):
        controller = MpcController(settings)
        state = np.array([1.0, 1.0, 0.0])
        result = controller.step(state, np.array([1.5, 1.0, 0.0]), obstacles)
        assert not result.escape and controller.escapes == 0


def test_escape_lookahead_is_validated():
    with pytest.raises(ValueError, match='escape_lookahead_s'):
        ControllerSettings(escape_lookahead_s=-1.0).validate()


CORNERED = dict(
    # cornering_0010 of the default campaign (seed 1), the paper's controller, noise-free: the
    # robot starts in the bottom-right pocket, its goal 1 m left along the wall; one obstacle
    # drives diagonally down-right into the corner at 0.166 m/s for 5.6 s.
    name='cornered', start=[2.1927, -0.2391, 2.5971], goal=[1.1778, -0.2391, -1.8087],
    arena=[-0.5, 2.5, -0.5, 2.5], duration=18.0, settle_time_s=3.0,
    moving_obstacles=[dict(address=11, radius=0.0944, start=[1.7456, -0.0911],
                           velocity=[0.1334, -0.0987], t_stop=5.5702)],
    plant=dict(integration='exact'), planner=dict(enabled=False),
    controller=dict(homotopy_candidates=1))


def test_closed_loop_cornered_robot_escapes_early_instead_of_being_pushed_out():
    """Offline, ideal feed (the scenario of campaign case cornering_0010): without the escape
    (lookahead 0) the robot backs away along the obstacle's travel into the corner; before the
    least-violation search (issue 18, part 2) it was hit there, with it it is pushed 0.2 m out of
    the arena by the search's input and arrives late. With the escape it leaves sideways early:
    no arena excursion, no search step, d_safe kept (5 mm tolerance), and sooner at the goal."""
    scenario = scenario_from_dict(CORNERED)
    results = {}
    for lookahead in (0.0, 3.5):
        simulator = ClosedLoopSimulator(scenario, feed='ideal', escape_lookahead_s=lookahead)
        log = simulator.run()
        results[lookahead] = (compute_metrics(log, simulator.judged),
                              simulator.controller.escapes)
    without, _ = results[0.0]
    with_escape, escapes = results[3.5]
    assert without['arena_excursion_max_m'] > 0.1 and without['fallback_steps'] > 0, without
    assert with_escape['collisions'] == 0, with_escape
    assert with_escape['min_clearance_m'] >= SETTINGS.d_safe - 0.005
    assert with_escape['reached'] and with_escape['arena_excursion_max_m'] == 0.0
    assert with_escape['fallback_steps'] == 0
    assert with_escape['time_to_goal_s'] < without['time_to_goal_s']
    # metrics.json counts the applied escapes (StepResult.escape per step)
    assert with_escape['escape_steps'] == escapes >= 1
    assert without['escape_steps'] == results[0.0][1] == 0
