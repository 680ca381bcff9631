"""Plant kinematics and noise (hand-computed), and the closed loop on every shipped scenario with
the real MPC-DCBF controller (real CasADi solves). Each scenario runs once per configuration: the
runs are cached for the module, so the whole file costs a few tens of CPU seconds."""
import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from mecanum_nav.model import euler_step, rollout
from mecanum_nav.scenario import PlantSettings, load_scenario, scenario_from_dict
from mecanum_nav.offline.simulator import (ClosedLoopSimulator, MecanumPlant, goal_errors,
                                   integrate_body_twist)
from mecanum_nav.runlog import compute_metrics
from mecanum_nav.navigation.modes import Reason

PAPER_SCENARIOS = ('setpoint_free', 'setpoint_static', 'setpoint_moving', 'square_free',
                   'square_static', 'square_static_moving')
NOISE_STD_M = 0.02
NOISY_SCENARIOS = ('setpoint_moving', 'square_static_moving')


# ------------------------------------------------------------------------------------ kinematics

def test_straight_motion_is_rotated_into_the_map_frame():
    pose = integrate_body_twist([1.0, 2.0, math.pi / 2], [0.5, 0.0, 0.0], 2.0)
    assert pose == pytest.approx([1.0, 3.0, math.pi / 2])
    pose = integrate_body_twist([0.0, 0.0, math.pi / 2], [0.0, 0.5, 0.0], 2.0)
    assert pose == pytest.approx([-1.0, 0.0, math.pi / 2])


def test_quarter_arc_forward_and_sideways():
    radius = 2.0 / math.pi  # v / omega with v = 1 m/s, omega = pi/2 rad/s
    forward = integrate_body_twist([0.0, 0.0, 0.0], [1.0, 0.0, math.pi / 2], 1.0)
    assert forward == pytest.approx([radius, radius, math.pi / 2])
    sideways = integrate_body_twist([0.0, 0.0, 0.0], [0.0, 1.0, math.pi / 2], 1.0)
    assert sideways == pytest.approx([-radius, radius, math.pi / 2])


def test_full_circle_returns_to_the_start():
    pose = integrate_body_twist([0.3, -0.2, 0.4], [0.2, 0.1, 2.0 * math.pi / 5.0], 5.0)
    assert pose[:2] == pytest.approx([0.3, -0.2], abs=1e-12)
    assert pose[2] == pytest.approx(0.4)   # heading wrapped into (-pi, pi]


def test_exact_step_agrees_with_the_euler_model_to_second_order():
    x, u = np.array([0.5, 0.5, 0.3]), np.array([0.26, -0.1, 1.8])
    for dt in (0.1, 0.01):
        difference = np.linalg.norm(integrate_body_twist(x, u, dt) - euler_step(x, u, dt))
        # |exact - Euler| = |v| * omega * dt^2 / 2 to leading order.
        assert difference == pytest.approx(np.hypot(u[0], u[1]) * u[2] * dt ** 2 / 2, rel=0.05)
        # the controller's model (midpoint heading): |v| dt (omega dt)^2 / 24, third order
        difference = np.linalg.norm(integrate_body_twist(x, u, dt) - rollout(x, [u], dt)[1])
        assert difference == pytest.approx(np.hypot(u[0], u[1]) * dt * (u[2] * dt) ** 2 / 24,
                                           rel=0.05)


def test_plant_without_lag_applies_the_command_and_wraps_heading():
    plant = MecanumPlant([0.0, 0.0, 3.1], PlantSettings())
    pose = plant.step([0.0, 0.0, 1.0], 0.1)
    assert pose[2] == pytest.approx(3.2 - 2.0 * math.pi)
    assert list(plant.applied_twist) == [0.0, 0.0, 1.0]


def test_first_order_actuator_lag_matches_the_step_response():
    tau, v, dt = 0.2, 0.2, 0.1
    plant = MecanumPlant([0.0, 0.0, 0.0], PlantSettings(actuator_time_constant_s=tau))
    pose = plant.step([v, 0.0, 0.0], dt)
    assert plant.applied_twist[0] == pytest.approx(v * (1.0 - math.exp(-dt / tau)))
    # Distance = integral of v (1 - exp(-t / tau)) over [0, dt].
    assert pose[0] == pytest.approx(v * (dt - tau * (1.0 - math.exp(-dt / tau))), rel=1e-9)
    assert pose[1] == pytest.approx(0.0)


def test_position_noise_is_seeded_gaussian_and_leaves_the_true_pose_alone():
    settings = PlantSettings(position_noise_std_m=NOISE_STD_M, seed=7)
    first, second = MecanumPlant([1.0, 1.0, 0.0], settings), MecanumPlant([1.0, 1.0, 0.0], settings)
    samples = np.array([first.measure() for _ in range(4000)])
    assert np.array_equal(samples[:10], np.array([second.measure() for _ in range(10)]))
    assert np.std(samples[:, 0]) == pytest.approx(NOISE_STD_M, rel=0.06)
    assert np.std(samples[:, 1]) == pytest.approx(NOISE_STD_M, rel=0.06)
    assert np.mean(samples[:, :2], axis=0) == pytest.approx([1.0, 1.0], abs=2e-3)
    assert np.all(samples[:, 2] == 0.0)
    assert list(first.pose) == [1.0, 1.0, 0.0]
    assert list(MecanumPlant([1.0, 1.0, 0.0]).measure()) == [1.0, 1.0, 0.0]


def test_plant_rejects_bad_commands_and_settings():
    plant = MecanumPlant([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match='^command: expected 3 finite numbers'):
        plant.step([0.1, float('nan'), 0.0], 0.1)
    with pytest.raises(ValueError, match=r'^plant\.actuator_time_constant_s'):
        MecanumPlant([0.0, 0.0, 0.0], PlantSettings(actuator_time_constant_s=-0.1))


def test_goal_errors_wrap_the_heading():
    position, heading = goal_errors([1.0, 1.0, math.pi - 0.01], [1.0, 1.03, -math.pi + 0.01])
    assert position == pytest.approx(0.03)
    assert heading == pytest.approx(0.02)


def test_simulator_imports_no_rospy():
    code = ('import sys, mecanum_nav.offline.simulator, mecanum_nav.offline.report, mecanum_nav.runlog, '
            'mecanum_nav.scenario, '
            'mecanum_nav.offline.simulate_cli; sys.exit(1 if "rospy" in sys.modules else 0)')
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0


# ------------------------------------------------------------------------------------ closed loop

_RUNS = {}


def run(name, controller=None, noise=0.0, seed=0):
    key = (name, controller, noise, seed)
    if key not in _RUNS:
        scenario = load_scenario(name)
        plant = dataclasses.replace(scenario.plant, position_noise_std_m=noise, seed=seed)
        overrides = {'controller': controller} if controller else {}
        log = ClosedLoopSimulator(scenario, plant_settings=plant, **overrides).run()
        _RUNS[key] = (scenario, log, compute_metrics(log, scenario))
    return _RUNS[key]


@pytest.mark.parametrize('name', PAPER_SCENARIOS)
def test_shipped_scenario_reaches_its_goal_safely_without_noise(name):
    scenario, log, metrics = run(name)
    d_safe = scenario.controller.d_safe
    assert metrics['controller'] == 'mpc-dcbf'
    assert metrics['reached'], metrics
    assert metrics['final_position_error_m'] <= 0.02
    assert metrics['final_heading_error_deg'] <= 2.0
    assert metrics['collisions'] == 0
    if scenario.num_obstacles:
        assert metrics['min_clearance_m'] >= d_safe - 0.005, metrics['obstacles']
    else:
        assert metrics['min_clearance_m'] is None
    # It stopped once settled, well before the scenario's time limit.
    assert log.t[-1] < scenario.duration
    if not scenario.is_setpoint:
        assert metrics['time_to_goal_s'] >= scenario.reference().duration() - 1e-9


@pytest.mark.parametrize('name', ['setpoint_moving', 'square_static_moving', 'square_static',
                                  'setpoint_static'])
def test_every_obstacle_engages_the_barrier(name):
    """The scenarios are real encounters: each obstacle's D-CBF constraint becomes active."""
    _, _, metrics = run(name)
    for obstacle in metrics['obstacles']:
        assert obstacle['active_steps'] > 0, obstacle


def test_square_free_tracks_the_reference_closely():
    _, _, metrics = run('square_free')
    assert metrics['rms_tracking_error_m'] < 0.02
    assert metrics['time_to_goal_s'] == pytest.approx(40.0, abs=1.0)


@pytest.mark.parametrize('name', NOISY_SCENARIOS)
def test_positive_clearance_with_marvelmind_like_noise(name):
    scenario, log, metrics = run(name, noise=NOISE_STD_M, seed=1)
    assert metrics['collisions'] == 0
    assert metrics['min_clearance_m'] > 0.0
    # The controller saw noisy poses: the measurement differs from the truth by about 2 cm.
    error = np.hypot(*(log.x_measured[:, :2] - log.x[:, :2]).T)
    assert np.sqrt(np.mean(error ** 2)) == pytest.approx(NOISE_STD_M * math.sqrt(2), rel=0.25)


def test_unconstrained_mpc_gets_closer_to_the_static_obstacle_than_mpc_dcbf():
    _, _, safe = run('setpoint_static')
    _, _, unsafe = run('setpoint_static', controller='mpc')
    assert unsafe['controller'] == 'mpc'
    assert unsafe['min_clearance_m'] < safe['min_clearance_m']
    assert unsafe['reached']


def test_log_rows_match_the_control_period_and_the_final_pose():
    scenario, log, metrics = run('setpoint_free')
    Ts = scenario.controller.Ts
    assert np.allclose(np.diff(log.t), Ts)
    assert log.control_step[:-1].all() and not log.control_step[-1]
    assert metrics['control_steps'] == len(log.t) - 1
    assert np.all(np.abs(log.u[:-1, :2]) <= scenario.controller.v_max + 1e-6)
    assert np.all(np.abs(log.u[:-1, 2]) <= scenario.controller.omega_max + 1e-6)
    assert metrics['solve_time_p50_ms'] > 0.0


def test_actuator_lag_run_still_reaches_the_goal():
    data = {'start': [0.0, 0.0, 0.0], 'goal': [0.6, 0.3, 0.5], 'duration': 12.0,
            'plant': {'actuator_time_constant_s': 0.15}}
    scenario = scenario_from_dict(data, default_name='lag')
    log = ClosedLoopSimulator(scenario).run()
    metrics = compute_metrics(log, scenario)
    assert metrics['reached'], metrics
    # With the lag the applied twist trails the command: the first step moved less than Ts * u.
    first_step = np.hypot(*(log.x[1, :2] - log.x[0, :2]))
    assert first_step < 0.1 * np.hypot(*log.u[0, :2]) * 0.8


def test_reference_nlp_back_end_closes_the_loop_too():
    scenario = load_scenario('setpoint_static')
    log = ClosedLoopSimulator(scenario, solver='ipopt').run()
    metrics = compute_metrics(log, scenario)
    assert metrics['solver'] == 'ipopt'
    assert metrics['reached'] and metrics['collisions'] == 0
    assert metrics['min_clearance_m'] >= scenario.controller.d_safe - 0.005


def test_obstacle_position_noise_perturbs_only_moving_obstacles():
    from mecanum_nav.offline.feed import IdealFeed
    from mecanum_nav.scenario import PlantSettings, scenario_from_dict
    scenario = scenario_from_dict({
        'start': [0, 0, 0], 'goal': [1, 0, 0], 'duration': 5.0,
        'static_obstacles': [{'position': [1.0, 1.0], 'radius': 0.1}],
        'moving_obstacles': [{'address': 11, 'radius': 0.1, 'start': [1.0, 1.5],
                              'velocity': [0.0, 0.0]}]})
    feed = IdealFeed(PlantSettings(obstacle_position_noise_std_m=0.05, seed=2))
    plant = MecanumPlant(scenario.start)
    seen = [feed.observe(0.0, plant, scenario)[1].obstacles for _ in range(2000)]
    assert all((o[0].x, o[0].y) == (1.0, 1.0) for o in seen)      # static: exact
    moving = np.array([[o[1].x, o[1].y] for o in seen])
    assert np.std(moving, axis=0) == pytest.approx([0.05, 0.05], rel=0.08)
    assert np.mean(moving, axis=0) == pytest.approx([1.0, 1.5], abs=0.01)


def test_dcbf_inequality_holds_in_closed_loop_on_the_controllers_own_model():
    """With the plant equal to the prediction model (one model step per period) every closed-loop
    step satisfies h(x_{k+1}) >= (1 - gamma) h(x_k) for every obstacle, so the clearance never
    drops below d_safe: the mm-level dips of the exact plant are model mismatch, not the loop."""
    scenario = load_scenario('square_static_moving')
    plant = dataclasses.replace(scenario.plant, integration='model', substeps=1)
    log = ClosedLoopSimulator(scenario, plant_settings=plant).run()
    gamma = scenario.controller.gamma
    residual = log.h[1:] - (1.0 - gamma) * log.h[:-1]
    assert residual[log.control_step[:-1]].min() >= -1e-6
    metrics = compute_metrics(log, scenario)
    assert metrics['min_clearance_m'] >= scenario.controller.d_safe - 1e-6
    assert metrics['reached']


def test_euler_plant_with_one_substep_is_eq_3_and_model_the_controllers_model():
    x, u = np.array([0.5, 0.5, 0.3]), np.array([0.26, -0.1, 1.8])
    plant = MecanumPlant(x, PlantSettings(integration='euler', substeps=1))
    assert plant.step(u, 0.1) == pytest.approx(euler_step(x, u, 0.1))
    plant = MecanumPlant(x, PlantSettings(integration='model', substeps=1))
    assert plant.step(u, 0.1) == pytest.approx(rollout(x, [u], 0.1)[1])
    with pytest.raises(ValueError, match=r'^plant\.integration: expected one of exact, euler, model'):
        PlantSettings(integration='rk4').validate()


def test_a_contact_between_control_instants_is_counted_from_the_plant_sub_steps():
    # No barrier ('mpc'), the robot held at its start (goal = start), r = 0.1. A post of
    # r = 0.05 at 5 m/s along x: 0.25 m before the robot at t = 0.1 s, 0.25 m past it at
    # 0.2 s: clearance 0.25 - 0.15 = 0.1 m at both control instants, but at the sub-step
    # t = 0.15 s (10 sub-steps of 0.01 s) it is on the robot: clearance -0.15 m.
    scenario = scenario_from_dict({
        'start': [1.0, 1.0, 0.0], 'goal': [1.0, 1.0, 0.0], 'duration': 0.4,
        'stop_when_reached': False, 'planner': {'enabled': False},
        'controller': {'controller': 'mpc', 'robot_radius': 0.1},
        'moving_obstacles': [{'address': 11, 'radius': 0.05, 'start': [0.25, 1.0],
                              'velocity': [5.0, 0.0]}]}, default_name='between_instants')
    log = ClosedLoopSimulator(scenario, feed='ideal').run()
    rows = log.clearance()[:, 0]
    assert rows[1] == pytest.approx(0.1) and rows[2] == pytest.approx(0.1)
    assert np.all(rows > 0.0)
    metrics = compute_metrics(log, scenario)
    assert metrics['collisions'] == 1
    assert metrics['min_clearance_m'] == pytest.approx(-0.15, abs=1e-6)
    assert metrics['arena_excursions'] == 0 and metrics['arena_excursion_max_m'] == 0.0


def test_a_silenced_obstacle_parked_on_the_line_is_held_for_and_never_hit_offline():
    # silent_parked offline, through the simulated Marvelmind system (its plant.localisation):
    # the hedgehog is silent from 3 s to 12 s while its obstacle parks on the robot's line; the
    # navigator holds ("obstacle silent") and the robot keeps d_safe - 5 mm from the true obstacle
    scenario = load_scenario('silent_parked')
    assert scenario.plant.localisation == 'marvelmind'
    simulator = ClosedLoopSimulator(scenario, commands=True)
    log = simulator.run()
    metrics = compute_metrics(log, simulator.judged)
    assert simulator.outcome(metrics) == 'reached'
    assert metrics['collisions'] == 0
    assert metrics['min_clearance_m'] >= scenario.controller.d_safe - 0.005
    held = [i for i, c in enumerate(simulator.commands) if c.reason == Reason.OBSTACLE_SILENT]
    assert len(held) >= 10
    t_held = np.array(held) * scenario.controller.Ts
    assert 3.0 < t_held.min() and t_held.max() < 12.5   # within the silence (+ its last fix)


def test_the_ideal_feed_refuses_a_silenced_hedgehog():
    with pytest.raises(ValueError, match=r'moving_obstacles\[0\]\.silent: .*Marvelmind feed'):
        ClosedLoopSimulator(load_scenario('silent_parked'), feed='ideal')
