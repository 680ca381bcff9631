"""Offline proof of the path layer: the shipped scenarios blocked_gap, goal_behind_obstacle and
u_trap, where the bare set-point MPC-DCBF parks at a safety circle for ever, are reached with the
path layer, noise-free, with the production back-end (qpOASES) and clearance >= d_safe - 5 mm.

The scenarios' ``planner`` section switches the path layer on in offline/simulator.py, which
calls ``PathLayer.update`` each control period before the reference is sampled."""
import numpy as np
import pytest

from mecanum_nav.controller.settings import DEFAULT_SOLVER
from mecanum_nav.offline.simulator import ClosedLoopSimulator
from mecanum_nav.runlog import compute_metrics
from mecanum_nav.scenario import load_scenario

SCENARIOS = ('blocked_gap', 'goal_behind_obstacle', 'u_trap')


def run(scenario, use_path_layer=True, path_layer_from_s=0.0):
    """The offline closed loop with the path layer (switched on at ``path_layer_from_s``, the
    bare set-point before); returns (RunLog, PathLayer)."""
    simulator = ClosedLoopSimulator(scenario, use_path_layer=use_path_layer,
                                    path_layer_from_s=path_layer_from_s)
    return simulator.run(), simulator.path_layer


@pytest.mark.parametrize('name', SCENARIOS)
def test_path_layer_reaches_the_goal_the_bare_controller_cannot(name):
    scenario = load_scenario(name)
    assert scenario.controller.solver == DEFAULT_SOLVER == 'qpoases'
    assert scenario.plant.position_noise_std_m == 0.0
    log, layer = run(scenario)
    metrics = compute_metrics(log, scenario)
    assert metrics['reached'], metrics
    assert metrics['final_position_error_m'] <= scenario.goal_tolerance_m
    assert metrics['collisions'] == 0
    assert metrics['min_clearance_m'] >= scenario.controller.d_safe - 0.005, metrics['obstacles']
    assert layer.status.state == 'reached'
    assert [reason for _, reason in layer.status.replan_log] == ['goal']   # planned once
    assert log.t[-1] < scenario.duration


@pytest.mark.parametrize('name', ['blocked_gap', 'u_trap'])
def test_bare_set_point_parks_at_the_safety_circles(name):
    """The scenarios are real traps: without the path layer the robot stops short, safely.
    (goal_behind_obstacle is no trap any more for the bare controller: the SCP's side rule for
    symmetric encounters takes it round the obstacle; the path layer reaches it too.)"""
    scenario = load_scenario(name)
    log, _ = run(scenario, use_path_layer=False)
    metrics = compute_metrics(log, scenario)
    assert not metrics['reached']
    assert metrics['final_position_error_m'] > 0.5
    assert metrics['min_clearance_m'] >= scenario.controller.d_safe - 0.005


def test_robot_parked_at_the_safety_circles_replans_and_reaches_the_goal():
    """The measured failure, then the fix: 15 s of bare set-point park the robot at the safety
    circles of blocked_gap; the path layer switched on there plans from where the robot is
    (a short escape first if it sits inside the clearance margin) and the robot arrives."""
    scenario = load_scenario('blocked_gap')
    log, layer = run(scenario, path_layer_from_s=15.0)
    metrics = compute_metrics(log, scenario)
    parked = log.x[int(round(15.0 / scenario.controller.Ts))]
    goal = scenario.reference().final_pose()
    assert np.hypot(parked[0] - goal[0], parked[1] - goal[1]) > 0.5
    assert metrics['reached'] and metrics['collisions'] == 0, metrics
    assert metrics['min_clearance_m'] >= scenario.controller.d_safe - 0.005


def test_furnished_room_30_static_5_moving_is_reached_with_every_obstacle_used():
    """Any number of obstacles (issue 19): 30 static and 5 moving in the 3 x 3 m arena, 8
    controller slots. The planner plans around all 30 statics; every step the navigator hands
    the controller its 8 slots, and no obstacle whose safety circle is within 0.1 m of the robot
    is left out of them (the threat ranking keeps the near ones)."""
    scenario = load_scenario('furnished_room')
    assert (len(scenario.static_obstacles), len(scenario.moving_obstacles)) == (30, 5)
    slots = scenario.controller.max_obstacles
    assert slots == 8
    simulator = ClosedLoopSimulator(scenario, commands=True)
    log = simulator.run()
    metrics = compute_metrics(log, scenario)
    assert metrics['reached'] and metrics['collisions'] == 0, metrics
    assert metrics['min_clearance_m'] >= scenario.controller.d_safe - 0.005
    layer = simulator.path_layer
    assert len(layer.status.plan.circles) == 30 and layer.status.plan.status == 'ok'
    reach = scenario.controller.robot_radius + scenario.controller.d_safe
    tracked = [c for c in simulator.commands if c.result is not None]
    assert len(tracked) >= 100
    close_steps = 0
    for command, x in zip(simulator.commands, log.x):
        if command.result is None:
            continue
        assert len(command.obstacles) == 35
        kept = {o.id for o in command.controller_obstacles}
        assert len(kept) == slots
        near = [o.id for o in command.obstacles
                if np.hypot(o.x - x[0], o.y - x[1]) - o.radius - reach < 0.1]
        assert len(near) > slots or set(near) <= kept, (near, kept)
        close_steps += bool(near)
    assert close_steps >= 20   # the room is tight: the check bites on many steps
