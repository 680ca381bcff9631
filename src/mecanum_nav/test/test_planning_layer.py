"""PathLayer (mecanum_nav.planning.layer): the first plan, each replanning trigger (goal, static
obstacles, off path, stall), the stall state and its reason, the refused goal, reached and idle;
and the path layer's settings and the scenario 'planner' mapping."""

import numpy as np
import pytest

from mecanum_common.settings import ParameterError
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.planning.layer import PathLayer
from mecanum_nav.planning.settings import PathLayerSettings
from mecanum_nav.reference import ProgressPathReference, SetpointReference
from mecanum_nav.scenario import load_scenario, scenario_from_dict

ARENA = (-0.5, 2.5, -0.5, 2.5)
START = np.array([0.0, 1.0, 0.0])
GOAL = np.array([2.0, 1.0, 0.0])
BLOCK = ObstacleState(x=1.0, y=1.0, radius=0.1, id=1000)


def _layer(**changes):
    settings = PathLayerSettings.from_dict(dict(dict(enabled=True, stall_time_s=2.0,
                                                     stall_timeout_s=5.0), **changes))
    return PathLayer(settings, ARENA, robot_radius=0.235, d_safe=0.03, v_max=0.26)


def test_first_plan_goes_around_and_the_reference_runs_at_the_fraction_of_v_max():
    layer = _layer()
    ref = layer.update(0.0, START, [BLOCK], GOAL)
    assert isinstance(ref, ProgressPathReference)
    assert layer.status.state == 'following' and layer.status.replan_log == [(0.0, 'goal')]
    assert ref.speed == pytest.approx(0.8 * 0.26)
    inflated = 0.1 + 0.235 + 0.03 + 0.05
    assert ref.path.distance_to([1.0, 1.0]) >= inflated - 1e-9
    assert np.allclose(ref.final_pose(), GOAL)


def test_free_line_gives_the_straight_path():
    layer = _layer()
    ref = layer.update(0.0, START, [ObstacleState(x=1.0, y=2.0, radius=0.1)], GOAL)
    assert ref.path.is_straight and ref.path.length == pytest.approx(2.0)


def test_goal_change_beyond_tolerance_replans_and_within_does_not():
    layer = _layer(goal_tolerance_m=0.05)
    layer.update(0.0, START, [BLOCK], GOAL)
    layer.update(0.1, START, [BLOCK], GOAL + [0.03, 0.0, 0.0])
    assert layer.status.replans == 1
    ref = layer.update(0.2, START, [BLOCK], GOAL + [0.0, 0.3, 0.0])
    assert layer.status.replans == 2 and layer.status.last_replan_reason == 'goal'
    assert np.allclose(ref.final_pose(), GOAL + [0.0, 0.3, 0.0])
    layer.update(0.3, START, [BLOCK], GOAL + [0.0, 0.3, 0.5])      # heading 0.5 rad > 0.05
    assert layer.status.replans == 3


def test_static_obstacle_change_beyond_tolerance_replans():
    layer = _layer(obstacle_tolerance_m=0.05)
    layer.update(0.0, START, [BLOCK], GOAL)
    jitter = ObstacleState(x=1.02, y=0.99, radius=0.11, id=1000)
    layer.update(0.1, START, [jitter], GOAL)
    assert layer.status.replans == 1
    moved = ObstacleState(x=1.0, y=1.2, radius=0.1, id=1000)
    layer.update(0.2, START, [moved], GOAL)
    assert layer.status.replan_log[-1] == (0.2, 'obstacles')
    added = ObstacleState(x=1.6, y=0.5, radius=0.1, id=1001)
    ref = layer.update(0.3, START, [moved, added], GOAL)
    assert layer.status.replans == 3
    assert ref.path.distance_to([1.6, 0.5]) >= 0.1 + 0.315 - 1e-9
    layer.update(0.4, START, [moved], GOAL)                          # removed
    assert layer.status.replans == 4


def test_robot_far_off_the_path_replans_from_where_it_is():
    layer = _layer(off_path_distance_m=0.5)
    layer.update(0.0, START, [BLOCK], GOAL)
    pushed = np.array([0.3, 0.2, 0.0])
    ref = layer.update(1.0, pushed, [BLOCK], GOAL)
    assert layer.status.last_replan_reason == 'off_path'
    assert np.allclose(ref.path.start, pushed[:2])


def test_stall_replans_after_stall_time_then_reports_stalled_after_the_timeout():
    layer = _layer(stall_time_s=2.0, stall_timeout_s=5.0)
    held = START     # the robot never moves (say, a person stands in the way)

    def run(k_from, k_to, pose=held):
        for k in range(k_from, k_to):
            ref = layer.update(round(0.1 * k, 10), pose, [BLOCK], GOAL)
        return ref

    run(0, 20)                                                        # up to t = 1.9 s
    assert [r for _, r in layer.status.replan_log] == ['goal'] and layer.status.state == 'following'
    run(20, 21)                                                       # t = 2.0 s
    assert layer.status.replan_log[-1] == (2.0, 'stall')
    run(21, 50)                                                       # up to t = 4.9 s
    assert layer.status.state == 'following'
    ref = run(50, 51)                                                 # t = 5.0 s
    assert layer.status.state == 'stalled'
    assert 'no progress toward the goal for 5.0 s' in layer.status.reason
    assert isinstance(ref, ProgressPathReference)                     # it keeps trying
    run(51, 80)
    assert [r for _, r in layer.status.replan_log] == ['goal', 'stall']   # one stall replan only
    # Released: progress along the path clears the state.
    for k in range(80, 90):
        layer.update(0.1 * k, np.append(ref.path.point_at(0.03 * (k - 79)), 0.0), [BLOCK], GOAL)
    assert layer.status.state == 'following' and layer.status.reason == ''


def test_stall_replan_plans_around_a_parked_moving_obstacle():
    layer = _layer(stall_time_s=2.0, stall_timeout_s=5.0, parked_obstacle_speed_m_s=0.05)
    goal = np.array([2.0, 1.0, 0.0])
    layer.update(0.0, START, [], goal)
    parked = ObstacleState(x=1.0, y=1.0, vx=0.01, vy=0.0, radius=0.1, id=7, is_static=False)
    held = np.array([0.5, 1.0, 0.0])
    for t in np.arange(0.1, 2.35, 0.1):
        ref = layer.update(t, held, [], goal, moving_obstacles=[parked])
    assert layer.status.last_replan_reason == 'stall'
    assert not ref.path.is_straight
    assert ref.path.distance_to([1.0, 1.0]) >= 0.1 + 0.315 - 1e-9


def _parked_layer():
    layer = _layer(stall_time_s=2.0, stall_timeout_s=5.0, parked_obstacle_speed_m_s=0.05)
    layer.update(0.0, START, [], GOAL)
    parked = ObstacleState(x=1.0, y=1.0, vx=0.01, vy=0.0, radius=0.1, id=7, is_static=False)
    held = np.array([0.5, 1.0, 0.0])
    for t in np.arange(0.1, 2.35, 0.1):
        layer.update(t, held, [], GOAL, moving_obstacles=[parked])
    assert layer.status.last_replan_reason == 'stall' and len(layer.parked) == 1
    return layer, held


@pytest.mark.parametrize('moved', [
    ObstacleState(x=1.0, y=1.0, vx=0.2, vy=0.0, radius=0.1, id=7, is_static=False),   # walks on
    ObstacleState(x=1.0, y=1.4, vx=0.0, vy=0.0, radius=0.1, id=7, is_static=False),   # stepped aside
    None])                                                                             # gone
def test_a_parked_mover_that_moves_on_is_forgotten_and_the_detour_dropped(moved):
    layer, held = _parked_layer()
    ref = layer.update(2.4, held, [], GOAL, moving_obstacles=[] if moved is None else [moved])
    assert layer.parked == [] and layer.status.last_replan_reason == 'parked'
    assert ref.path.is_straight                     # no detour round the ghost
    # and it stays forgotten: no replan on the next tick
    replans = layer.status.replans
    layer.update(2.5, held, [], GOAL, moving_obstacles=[] if moved is None else [moved])
    assert layer.status.replans == replans


def test_a_mover_still_parked_is_kept():
    layer, held = _parked_layer()
    still = ObstacleState(x=1.02, y=1.0, vx=0.01, vy=0.0, radius=0.1, id=7, is_static=False)
    layer.update(2.4, held, [], GOAL, moving_obstacles=[still])   # 2 cm < obstacle_tolerance_m
    assert len(layer.parked) == 1 and layer.status.last_replan_reason == 'stall'


def test_path_sides_and_a_replan_that_flips_a_side_counts_as_a_switch():
    from mecanum_nav.planning.layer import path_sides
    from mecanum_nav.planning.geometry import LinePiece, PlannedPath
    line = PlannedPath([LinePiece([0.0, 1.0], [2.0, 1.0])])   # along +x
    above = ObstacleState(x=1.0, y=1.3, radius=0.1, id=1)       # 0.2 m from the path's edge: left
    below = ObstacleState(x=1.0, y=0.75, radius=0.1, id=2)      # 0.15 m: right
    far = ObstacleState(x=1.0, y=2.0, radius=0.1, id=3)         # 0.9 m: no side
    assert path_sides(line, [far, below, above], 0.3) == ((1, -1), (2, 1))
    layer = _layer()
    layer.update(0.0, START, [BLOCK], GOAL)
    first = dict(layer.status.sides)[BLOCK.id]
    assert layer.status.topology_switches == 0
    # The block moves 0.25 m to the side the path took: the replan goes round the other side.
    # (side -1: the block on the path's left, the path below it; move the block down)
    shifted = ObstacleState(x=1.0, y=1.0 + 0.25 * first, radius=0.1, id=BLOCK.id)
    layer.update(0.1, START, [shifted], GOAL)
    assert layer.status.last_replan_reason == 'obstacles'
    assert dict(layer.status.sides)[BLOCK.id] == -first
    assert layer.status.topology_switches == 1
    # ... and back across the line: round the first side again, the second switch.
    back = ObstacleState(x=1.0, y=1.0 - 0.25 * first, radius=0.1, id=BLOCK.id)
    layer.update(0.15, START, [back], GOAL)
    assert dict(layer.status.sides)[BLOCK.id] == first
    assert layer.status.topology_switches == 2
    layer.update(0.2, START, [shifted], np.array([2.0, 1.5, 0.0]))   # a new goal: counted afresh
    assert layer.status.topology_switches == 0


def test_an_obstacle_behind_the_robot_at_a_replan_is_no_side_switch():
    from mecanum_nav.planning.layer import path_sides
    layer = _layer()
    ref = layer.update(0.0, START, [BLOCK], GOAL)
    first = dict(layer.status.sides)[BLOCK.id]   # -1: the path below the block (y < 1)
    before = ref.path.point_at(0.4)              # on the path, 0.4 m before the block
    layer.update(1.0, np.array([before[0], before[1], 0.0]), [BLOCK], GOAL)
    # Pushed past the block on its other side, to 0.45 m beyond it and 0.3 m beside it: the
    # path from there to the goal (2, 1) only leaves the block: the bearing from the block turns
    # by atan(0.3 / 0.45) = 34 degrees < 45 along it, no side; the old path's rest had one.
    pushed = np.array([1.45, 1.0 - 0.3 * first, 0.0])
    assert layer.replan(2.0, pushed, [BLOCK], 'sight')
    assert layer.status.last_replan_reason == 'sight'
    assert BLOCK.id not in dict(layer.status.sides)
    assert layer.status.topology_switches == 0
    # (its nearest point of the new path is the first: the side the path's first heading gave
    # it, the other one, was counted as a switch before the swept-angle rule)
    path = layer.reference.path
    assert path.project((BLOCK.x, BLOCK.y))[0] == 0.0
    assert path_sides(path, [BLOCK], 0.4) == ()
    # Beside the block on its other side (0.42 m from its centre, 5 cm before it), the new
    # path does go round it, on that other side (the bearing turns by 97 degrees): a switch.
    layer = _layer()
    layer.update(0.0, START, [BLOCK], GOAL)
    layer.update(1.0, np.array([before[0], before[1], 0.0]), [BLOCK], GOAL)
    assert layer.replan(2.0, np.array([0.95, 1.0 - 0.42 * first, 0.0]), [BLOCK], 'sight')
    assert dict(layer.status.sides)[BLOCK.id] == -first
    assert layer.status.topology_switches == 1


def test_a_still_clear_path_keeps_its_side_when_the_other_side_is_only_a_little_shorter():
    layer = _layer(obstacle_tolerance_m=0.01)
    ref = layer.update(0.0, START, [BLOCK], GOAL)
    first = dict(layer.status.sides)[BLOCK.id]
    # The block moves 4 cm toward the path: the path (0.05 m clearance margin) is still clear
    # (0.375 m >= 0.365 m from the centre), the other side is now the shorter one, by ~1 %.
    nudged = ObstacleState(x=1.0, y=1.0 + 0.04 * first, radius=0.1, id=BLOCK.id)
    kept = layer.update(0.1, START, [nudged], GOAL)
    assert layer.status.last_replan_reason == 'obstacles'
    assert kept is ref and dict(layer.status.sides)[BLOCK.id] == first
    assert layer.status.topology_switches == 0
    # With no hysteresis the shorter side wins, and that is a switch.
    layer = _layer(obstacle_tolerance_m=0.01, topology_hysteresis=0.0)
    layer.update(0.0, START, [BLOCK], GOAL)
    layer.update(0.1, START, [nudged], GOAL)
    assert dict(layer.status.sides)[BLOCK.id] == -first and layer.status.topology_switches == 1


def test_a_replan_from_off_the_path_routes_round_a_slow_mover_without_parking_it():
    layer = _layer()
    layer.update(0.0, START, [BLOCK], GOAL)
    side = dict(layer.status.sides)[BLOCK.id]   # -1: the block on the path's left, path below
    # The robot is pushed 0.65 m off the path, further to the path's side; from there the route
    # on that side of the block is the short one, unless a slow cart (0.3 m radius, 0.03 m/s)
    # standing beside the block seals it (its inflated circle overlaps the block's and reaches
    # the arena bound).
    pushed = np.array([0.2, 1.0 + 0.75 * side, 0.0])
    cart = ObstacleState(x=1.0, y=1.0 + 0.65 * side, vx=0.03, vy=0.0, radius=0.3, id=11,
                         is_static=False)
    ref = layer.update(0.1, pushed, [BLOCK], GOAL, moving_obstacles=[cart])
    assert layer.status.last_replan_reason == 'off_path'
    assert dict(layer.status.sides)[BLOCK.id] == -side          # round the block's free side
    assert ref.path.distance_to([cart.x, cart.y]) >= 0.3 + 0.315 - 1e-9
    assert layer.parked == []                                   # planned round, not parked
    # a fast one is the MPC's business: the short route, as without it
    layer = _layer()
    layer.update(0.0, START, [BLOCK], GOAL)
    fast = ObstacleState(x=cart.x, y=cart.y, vx=0.3, vy=0.0, radius=0.3, id=12, is_static=False)
    layer.update(0.1, pushed, [BLOCK], GOAL, moving_obstacles=[fast])
    assert layer.status.last_replan_reason == 'off_path'
    assert dict(layer.status.sides)[BLOCK.id] == side


def test_no_path_refuses_the_goal_once_and_retries_when_the_obstacles_change():
    wall = [ObstacleState(x=1.0, y=y, radius=0.1, id=1000 + i)
            for i, y in enumerate(np.arange(-0.3, 2.6, 0.5))]
    layer = _layer()
    assert layer.update(0.0, START, wall, GOAL) is None
    assert layer.status.state == 'no_path' and 'no collision-free path' in layer.status.reason
    assert layer.update(0.1, START, wall, GOAL) is None
    assert layer.status.replans == 1                                  # not replanned every tick
    ref = layer.update(0.2, START, wall[:3], GOAL)                     # part of the wall removed
    assert isinstance(ref, ProgressPathReference) and layer.status.state == 'following'


def test_goal_inside_a_safety_circle_is_refused():
    layer = _layer()
    assert layer.update(0.0, START, [ObstacleState(x=2.0, y=1.2, radius=0.1)], GOAL) is None
    assert layer.status.state == 'no_path' and 'inside its safety circle' in layer.status.reason


def test_reached_is_never_stalled_and_no_goal_is_idle():
    layer = _layer(stall_time_s=1.0, stall_timeout_s=2.0)
    layer.update(0.0, START, [BLOCK], GOAL)
    for t in np.arange(0.1, 10.0, 0.1):
        ref = layer.update(t, GOAL + [0.01, 0.0, 0.0], [BLOCK], GOAL)
    assert layer.status.state == 'reached' and layer.status.replans == 1
    assert np.allclose(ref.sample(10.0, 0.1, 3), np.tile(GOAL, (3, 1)))
    assert layer.update(10.1, GOAL, [BLOCK], None) is None and layer.status.state == 'idle'


def test_start_at_the_goal_gives_the_set_point():
    layer = _layer()
    ref = layer.update(0.0, GOAL, [BLOCK], GOAL)
    assert isinstance(ref, SetpointReference) and layer.status.state == 'reached'


def test_settings_defaults_come_from_the_yaml_and_bad_values_name_the_parameter():
    settings = PathLayerSettings.from_dict({})
    assert settings.enabled is False and settings.speed_fraction == 0.8 and settings.heading == 'goal'
    with pytest.raises(ParameterError, match='speed_fraction'):
        PathLayerSettings.from_dict({'speed_fraction': 1.5})
    with pytest.raises(ParameterError, match='no such parameter'):
        PathLayerSettings.from_dict({'speed': 0.2})
    with pytest.raises(ParameterError, match='stall_timeout_s'):
        PathLayerSettings.from_dict({'stall_time_s': 10.0, 'stall_timeout_s': 5.0})


def _scenario(**extra):
    data = {'start': [0.0, 1.0, 0.0], 'goal': [2.0, 1.0, 0.0], 'duration': 10.0}
    data.update(extra)
    return scenario_from_dict(data)


def test_scenario_planner_mapping_is_optional_and_validated():
    # a goal without planner: what a clicked goal gets (config/mpc_dcbf.yaml path_layer, K = 3)
    assert _scenario().uses_planner and _scenario().controller.homotopy_candidates == 3
    bare = _scenario(planner={'enabled': False})
    assert not bare.uses_planner and bare.controller.homotopy_candidates == 3
    assert scenario_from_dict({'start': [0, 0, 0], 'duration': 5.0, 'path': {
        'type': 'line', 'start': [0, 0], 'end': [1, 0], 'speed': 0.1}}).planner is None
    scenario = _scenario(planner={'enabled': True, 'clearance_margin_m': 0.1})
    assert scenario.uses_planner and scenario.planner.clearance_margin_m == 0.1
    with pytest.raises(ValueError, match=r'^planner.clearance_margin_m: .*-1'):
        _scenario(planner={'enabled': True, 'clearance_margin_m': -1})
    with pytest.raises(ValueError, match='planner.enabled: the path layer plans to a goal'):
        scenario_from_dict({'start': [0, 0, 0], 'duration': 5.0, 'planner': {'enabled': True},
                            'path': {'type': 'line', 'start': [0, 0], 'end': [1, 0], 'speed': 0.1}})


@pytest.mark.parametrize('name', ['blocked_gap', 'goal_behind_obstacle', 'u_trap'])
def test_shipped_path_layer_scenarios_enable_the_planner(name):
    scenario = load_scenario(name)
    assert scenario.uses_planner and scenario.is_setpoint


@pytest.mark.parametrize('name', ['setpoint_free', 'setpoint_static', 'setpoint_moving',
                                  'square_free', 'square_static', 'square_static_moving'])
def test_paper_scenarios_do_not_use_the_planner(name):
    assert not load_scenario(name).uses_planner
