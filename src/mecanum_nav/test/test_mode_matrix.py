"""The scenario x mode matrix: every shipped scenario with a goal runs offline in the paper's mode
(bare goal, one candidate) and in the shipped mode (what mpc_dcbf gives any goal: the path layer
and three homotopy candidates), and the shipped mode must pass every class the paper's mode
passes:

* reached wherever the paper mode reaches (no goal the paper reaches is refused), in at most
  ``TIME_FACTOR`` times the paper's time; reached also where the paper mode parks or stalls
  (local minima the path layer exists for), except the scenarios built to have no path
  (``NO_PATH``), which must be refused;
* no collision and clearance >= d_safe - ``MARGIN_M`` (ground truth), and at most two changes of
  side (``topology_switches``: no chatter);
* an obstacle slower than a quarter of the robot's speed on the robot's way is overtaken: the
  goal is reached in at most ``OVERTAKE_FACTOR`` times an empty run of the same task;
* executed = certified (issue 18): in both modes base_node never rescales or rate-limits a command
  the navigator sent (``base_changes``: base_node's own saturate / limit_acceleration, tick by
  tick at its rate, on the logged commands, with the shipped robot description and base.yaml).

A sample of the shipped-mode matrix also runs through the whole node graph (sim.launch).
"""
import dataclasses
import math

import numpy as np
import pytest
import yaml

from mecanum_base.kinematics import inverse_kinematics, limit_acceleration, saturate
from mecanum_base.robot import robot_description
from mecanum_base.settings import BaseNodeSettings

from mecanum_nav.offline import graph_campaign
from mecanum_nav.offline.simulator import ClosedLoopSimulator
from mecanum_nav.runlog import compute_metrics
from mecanum_nav.scenario import (MODE_PAPER, MODE_SHIPPED, load_scenario, mapping_in_mode,
                                  read_scenario_mapping, scenario_from_dict, shipped_scenarios)

MARGIN_M = 0.005
TIME_FACTOR = 1.25
"""The shipped mode may take at most this times the paper's time to a goal both reach (the path
layer's detours keep a clearance margin the bare goal does not)."""
OVERTAKE_FACTOR = 2.0
NO_PATH = {'sealed_wall': 'a wall of posts seals the arena: no collision-free path exists'}
GOAL_SCENARIOS = [name for name in shipped_scenarios()
                  if load_scenario(name).is_setpoint and not load_scenario(name).is_fleet]


def base_changes(log, Ts, max_wheel_accel=None):
    """(saturated commands, acceleration-limited ticks) of base_node fed the run's commands:
    each command is held for one control period Ts, i.e. Ts * rate_hz ticks of base_node's
    on_tick (saturate when the command arrives, limit_acceleration from the last published wheel
    speeds every tick), with the shipped geometry, limits and rate (``max_wheel_accel``
    [rad/s^2]: another acceleration limit than the shipped one)."""
    geometry = robot_description().geometry()
    if max_wheel_accel is not None:
        geometry = dataclasses.replace(geometry, max_wheel_accel_rad_s2=float(max_wheel_accel))
    rate_hz = float(BaseNodeSettings.defaults()['rate_hz'])
    ticks = int(round(Ts * rate_hz))
    assert abs(ticks - Ts * rate_hz) < 1e-9, 'Ts is not a whole number of base ticks'
    published, saturated, limited = np.zeros(4), 0, 0
    for u in log.u[log.control_step]:
        target, factor = saturate(inverse_kinematics(geometry, *u), geometry.max_wheel_speed_rad_s)
        saturated += factor < 1.0
        for _ in range(ticks):
            published, active = limit_acceleration(published, target,
                                                   geometry.max_wheel_accel_rad_s2, 1.0 / rate_hz)
            limited += active
    return saturated, limited


def run(scenario, feed=None):
    """(outcome, metrics) of the scenario offline; metrics also hold 'base_saturated' and
    'base_accel_limited_ticks' (base_changes)."""
    simulator = ClosedLoopSimulator(scenario, feed=feed)
    log = simulator.run()
    metrics = compute_metrics(log, simulator.judged)
    metrics['base_saturated'], metrics['base_accel_limited_ticks'] = base_changes(
        log, scenario.controller.Ts)
    return simulator.outcome(metrics), metrics


def assert_certified(metrics, label):
    """The base executed every command unchanged (executed = certified)."""
    assert (metrics['base_saturated'], metrics['base_accel_limited_ticks']) == (0, 0), label


def test_the_base_check_counts_saturated_and_limited_commands():
    """The certified-command check below can fail: with a 60 rad/s^2 limit a step from rest to
    0.2 m/s (5 rad/s) takes 5 ticks of 1.2 rad/s, 4 of them limited; a command beyond the
    wheel speed limit is saturated. (The shipped robot has no acceleration limit configured:
    mecanum_base README; with one, test_controller_rate.py checks the MPC's commands.)"""
    log = type('Log', (), {'u': np.array([[0.2, 0.0, 0.0]]), 'control_step': np.array([True])})
    assert base_changes(log, 0.1, max_wheel_accel=60.0) == (0, 4)
    fast = type('Log', (), {'u': np.array([[0.9, 0.0, 0.0]]), 'control_step': np.array([True])})
    assert base_changes(fast, 0.1, max_wheel_accel=0.0) == (1, 0)   # 22.5 rad/s > 20


def assert_safe(metrics, d_safe, label):
    assert metrics['collisions'] == 0, label
    clearance = metrics['min_clearance_m']
    if clearance is not None:
        assert clearance >= d_safe - MARGIN_M, '%s: clearance %.4f m' % (label, clearance)


def test_the_matrix_covers_every_goal_scenario():
    assert len(GOAL_SCENARIOS) >= 10
    assert {'setpoint_static', 'setpoint_moving', 'head_on', 'slow_obstacle_ahead', 'u_trap',
            'sealed_wall'} <= set(GOAL_SCENARIOS)


def test_modes_rewrite_only_what_a_goal_gets():
    _, data = read_scenario_mapping('u_trap')
    paper = scenario_from_dict(mapping_in_mode(data, MODE_PAPER))
    shipped = scenario_from_dict(mapping_in_mode(data, MODE_SHIPPED))
    assert not paper.uses_planner and paper.controller.homotopy_candidates == 1
    assert shipped.uses_planner and shipped.controller.homotopy_candidates == 3
    assert paper.static_obstacles == shipped.static_obstacles and \
        paper.controller.v_max == shipped.controller.v_max
    _, square = read_scenario_mapping('square_static')
    assert mapping_in_mode(square, MODE_SHIPPED) == square   # a trajectory: both modes alike
    with pytest.raises(ValueError, match='mode'):
        mapping_in_mode(data, 'fast')


@pytest.mark.parametrize('name', GOAL_SCENARIOS)
def test_shipped_mode_passes_what_the_paper_mode_passes(name):
    paper_outcome, paper = run(load_scenario(name, mode=MODE_PAPER))
    shipped_scenario = load_scenario(name, mode=MODE_SHIPPED)
    outcome, shipped = run(shipped_scenario)
    d_safe = shipped_scenario.controller.d_safe
    assert_safe(shipped, d_safe, name)
    assert_certified(paper, '%s (paper mode)' % name)
    assert_certified(shipped, '%s (shipped mode)' % name)
    # no chatter: the navigator changes sides (movers' candidates, replanned paths) at most twice
    assert shipped['topology_switches'] <= 2 and not shipped['topology_chatter'], name
    if name in NO_PATH:
        assert outcome == 'refused', (name, NO_PATH[name])
        assert paper_outcome != 'reached'
        return
    assert outcome == 'reached', '%s: shipped %s (paper %s)' % (name, outcome, paper_outcome)
    if paper_outcome == 'reached':
        assert shipped['time_to_goal_s'] <= TIME_FACTOR * paper['time_to_goal_s'] + 1e-9, \
            '%s: shipped %.1f s, paper %.1f s' % (name, shipped['time_to_goal_s'],
                                                  paper['time_to_goal_s'])


def overtaking_task(speed, offset, bend, feed):
    """The robot from (0, 1) to (2.2, 1) (goal tolerance 5 cm, as the campaign's); an obstacle
    (radius 0.1 m) 0.45 m ahead on its line (``offset`` [m] to the side) walking the same way at
    ``speed`` [m/s] until it is 0.8 m short of the goal (it does not take the goal); with ``bend``
    a post the path layer must plan around (at (1.5, 0.78)), so the path is not a line."""
    data = {
        'name': 'overtake', 'start': [0.0, 1.0, 0.0], 'goal': [2.2, 1.0, 0.0],
        'arena': [-0.5, 2.5, -0.5, 2.5], 'duration': 30.0, 'goal_tolerance_m': 0.05,
        'static_obstacles': [{'position': [1.5, 0.78], 'radius': 0.08}] if bend else [],
        'moving_obstacles': [] if speed is None else [
            {'address': 11, 'radius': 0.1, 'start': [0.45, 1.0 + offset],
             'velocity': [speed, 0.0], 't_stop': round((2.2 - 0.8 - 0.45) / speed, 3)}],
        'plant': {'localisation': feed},
    }
    return scenario_from_dict(data)


# At the factor's edge today (closing note of issue 21): a post the path bends around, a
# 0.04-0.06 m/s mover 3 cm to the post's side and the Marvelmind feed (12.2-12.8 s against 6.4 s
# empty): the robot dodges the mover to the post's far side, the replan from there takes the
# post's side the mover is about to walk past, and the robot waits for it until the path ahead
# is out of its sight.
@pytest.mark.parametrize('speed,offset,bend,feed', [
    (0.02, 0.0, False, 'ideal'), (0.04, 0.03, False, 'ideal'), (0.06, 0.0, False, 'ideal'),
    (0.06, -0.03, False, 'ideal'), (0.06, 0.0, True, 'ideal'), (0.02, 0.03, True, 'ideal'),
    (0.06, 0.0, False, 'marvelmind'), (0.02, 0.03, True, 'marvelmind'),
    (0.04, 0.0, True, 'marvelmind'), (0.06, -0.03, True, 'marvelmind')])
def test_a_slow_obstacle_ahead_is_overtaken(speed, offset, bend, feed):
    scenario = overtaking_task(speed, offset, bend, feed)
    assert speed < scenario.controller.v_max / 4.0
    _, empty = run(overtaking_task(None, 0.0, bend, feed))
    outcome, metrics = run(scenario)
    label = 'speed %.2f offset %.2f bend %s %s' % (speed, offset, bend, feed)
    assert_safe(metrics, scenario.controller.d_safe, label)
    assert outcome == 'reached', label
    assert metrics['time_to_goal_s'] <= OVERTAKE_FACTOR * empty['time_to_goal_s'], \
        '%s: %.1f s against %.1f s empty' % (label, metrics['time_to_goal_s'],
                                             empty['time_to_goal_s'])
    # it passed the obstacle: it arrived before the obstacle could be 0.3 m short of the goal
    assert 0.45 + speed * metrics['time_to_goal_s'] < 2.2 - 0.3


@pytest.mark.integration
@pytest.mark.parametrize('name', ['setpoint_static', 'setpoint_moving'])
def test_shipped_mode_sample_through_the_node_graph(name, tmp_path, graph_ready):
    """The paper's set-point scenarios, run in the shipped mode through sim.launch: reached,
    no collision, margin kept (mission_monitor on ground truth)."""
    _, data = read_scenario_mapping(name)
    path = tmp_path / ('%s_shipped.yaml' % name)
    path.write_text(yaml.safe_dump(mapping_in_mode(data, MODE_SHIPPED)))
    assert load_scenario(str(path)).uses_planner
    record = graph_campaign.run_graph_case(graph_campaign.scenario_task(
        str(path), str(tmp_path / 'out'), seed=1))
    assert record['error'] is None, record['error']
    assert record['reached'], record
    assert record['collisions'] == 0
    assert record['min_clearance_m'] >= 0.03 - MARGIN_M
    assert math.isfinite(record['time_to_goal_s']) and np.isfinite(record['min_clearance_m'])


@pytest.mark.parametrize('name', GOAL_SCENARIOS)
def test_with_an_acceleration_limit_the_base_never_changes_a_command(name):
    """The shipped robot description has no acceleration limit (so base_changes above counts
    only saturation there); a robot configured with one (60 rad/s^2, about 0.4 m/s^2 at the
    rim) gets the MPC's wheel-speed rate rows, and base_node, fed every command of the
    shipped-mode run (every goal scenario) tick by tick with the same limit, must never limit
    or rescale one."""
    scenario = load_scenario(name, mode=MODE_SHIPPED)
    scenario = dataclasses.replace(scenario,
                                   controller=scenario.controller.replace(max_wheel_accel=60.0))
    assert scenario.controller.uses_wheel_rate_limit
    simulator = ClosedLoopSimulator(scenario)
    log = simulator.run()
    metrics = compute_metrics(log, simulator.judged)
    assert_safe(metrics, scenario.controller.d_safe, name)
    assert base_changes(log, scenario.controller.Ts, max_wheel_accel=60.0) == (0, 0), name
