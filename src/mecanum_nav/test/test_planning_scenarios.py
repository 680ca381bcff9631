"""Offline proof of the path layer: the shipped scenarios blocked_gap, goal_behind_obstacle and
u_trap, where the bare set-point MPC-DCBF parks at a safety circle for ever, are reached with the
path layer, noise-free, with the production back-end (qpOASES) and clearance >= d_safe - 5 mm.

offline/simulator.py samples ``scenario.reference()`` by time and gives a reference no robot
pose, so the loop here is the simulator's own loop (same plant, same recorder and metrics) with
``PathLayer.update`` called each control period before the reference is sampled."""
import math

import numpy as np
import pytest

from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.controller.settings import DEFAULT_SOLVER
from mecanum_nav.offline.report import RunLogRecorder, compute_metrics
from mecanum_nav.offline.simulator import MecanumPlant, goal_errors
from mecanum_nav.planning.layer import PathLayer
from mecanum_nav.reference import SetpointReference
from mecanum_nav.scenario import load_scenario

SCENARIOS = ('blocked_gap', 'goal_behind_obstacle', 'u_trap')


def run(scenario, use_path_layer=True, path_layer_from_s=0.0):
    """The ClosedLoopSimulator loop with the path layer (switched on at ``path_layer_from_s``,
    the bare set-point before); returns (RunLog, PathLayer)."""
    settings = scenario.controller
    Ts, N = settings.Ts, settings.N
    controller = MpcController(settings)
    plant = MecanumPlant(scenario.start, scenario.plant)
    layer = PathLayer.for_controller(scenario.planner, settings)
    recorder = RunLogRecorder(scenario_name=scenario.name, controller=settings.controller,
                              solver=settings.solver, Ts=Ts, robot_radius=settings.robot_radius,
                              d_safe=settings.d_safe)
    goal = np.asarray(scenario.goal, dtype=float)
    in_tolerance = 0.0
    steps = int(math.ceil(scenario.duration / Ts - 1e-9))
    t = 0.0
    for k in range(steps):
        t = k * Ts
        obstacles = scenario.obstacles_at(t)
        measured = plant.measure()
        if use_path_layer and t >= path_layer_from_s - 1e-9:
            reference = layer.update(t, measured, [o for o in obstacles if o.is_static], goal,
                                     [o for o in obstacles if not o.is_static])
            assert reference is not None, layer.status.reason
        else:
            reference = SetpointReference(goal)
        x_ref = reference.sample(t, Ts, N + 1)
        result = controller.step(measured, x_ref, obstacles)
        recorder.append(t=t, x=plant.pose, x_measured=measured, u=result.u, x_ref=x_ref[0],
                        obstacles=obstacles, result=result)
        plant.step(result.u, Ts)
        position_error, heading_error = goal_errors(plant.pose, goal)
        within = (position_error <= scenario.goal_tolerance_m
                  and heading_error <= scenario.goal_tolerance_rad)
        in_tolerance = in_tolerance + Ts if within else 0.0
        if within and in_tolerance >= scenario.settle_time_s - 1e-9:
            t = (k + 1) * Ts
            break
    else:
        t = steps * Ts
    recorder.append_final(t=t, x=plant.pose, x_ref=goal, obstacles=scenario.obstacles_at(t))
    return recorder.to_log(), layer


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


@pytest.mark.parametrize('name', SCENARIOS)
def test_bare_set_point_parks_at_the_safety_circles(name):
    """The scenarios are real traps: without the path layer the robot stops short, safely."""
    scenario = load_scenario(name)
    log, _ = run(scenario, use_path_layer=False)
    metrics = compute_metrics(log, scenario)
    assert not metrics['reached']
    assert metrics['final_position_error_m'] > 0.5
    assert metrics['min_clearance_m'] >= scenario.controller.d_safe - 0.005


def test_robot_parked_at_the_safety_circle_escapes_and_reaches_the_goal():
    """The measured failure, then the fix: 15 s of bare set-point park the robot at the safety
    circle (inside the clearance margin); the path layer switched on there plans from the nearest
    free point (a short escape straight away from the obstacle) and the robot arrives."""
    scenario = load_scenario('goal_behind_obstacle')
    log, layer = run(scenario, path_layer_from_s=15.0)
    metrics = compute_metrics(log, scenario)
    parked = log.x[int(round(15.0 / scenario.controller.Ts))]
    assert np.hypot(parked[0] - 1.4, parked[1] - 1.0) == pytest.approx(0.15 + 0.265, abs=0.01)
    assert layer.status.plan.start_escape is not None
    assert metrics['reached'] and metrics['collisions'] == 0, metrics
    assert metrics['min_clearance_m'] >= scenario.controller.d_safe - 0.005
