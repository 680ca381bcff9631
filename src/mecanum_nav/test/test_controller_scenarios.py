"""Closed-loop safety of the production back-end (offline simulator, noise-free): symmetric
encounters (head-on, goal behind the obstacle, start on the line) handled by the side rule, never
less safe than the IPOPT reference, and the paper scenarios' commands within the wheel limits."""
import glob
import os

import numpy as np
import pytest

from mecanum_nav.offline.simulator import simulate
from mecanum_nav.runlog import compute_metrics
from mecanum_nav.scenario import load_scenario, scenario_from_dict

D_SAFE = 0.03
SCENARIOS = os.path.join(os.path.dirname(__file__), '..', 'scenarios')
# Obstacles on the line from the robot to its goal: the problem is mirror-symmetric about it.
SYMMETRIC = {
    'head_on': dict(start=[0.0, 1.0, 0.0], goal=[2.0, 1.0, 0.0], duration=25.0,
                    moving_obstacles=[dict(address=11, radius=0.1, start=[2.4, 1.0],
                                           velocity=[-0.15, 0.0])]),
    'goal_behind_obstacle': dict(start=[0.75, 1.0, 0.0], goal=[2.0, 1.0, 0.0], duration=25.0,
                                 static_obstacles=[dict(position=[1.0, 1.0], radius=0.1)]),
    'start_on_the_line': dict(start=[0.0, 1.0, 0.0], goal=[2.0, 1.0, 0.0], duration=25.0,
                              static_obstacles=[dict(position=[1.0, 1.0], radius=0.1)]),
}


REFUSED_SCENARIOS = ('sealed_wall',)   # no collision-free path: the goal must be refused


def run(scenario, **overrides):
    log = simulate(scenario, **overrides)
    return log, compute_metrics(log, scenario)


@pytest.mark.parametrize('name', sorted(SYMMETRIC))
def test_symmetric_encounter_is_passed_by_the_production_backend(name):
    scenario = scenario_from_dict(dict(SYMMETRIC[name], name=name))
    log, metrics = run(scenario)
    assert metrics['reached'], metrics
    clearance = log.clearance()[:, 0]
    if clearance[0] >= D_SAFE:
        assert metrics['min_clearance_m'] >= D_SAFE - 0.005
    else:
        # Started inside the margin: the clearance never decreases while inside.
        inside = clearance[:-1] < D_SAFE
        assert np.all(clearance[1:][inside] >= clearance[:-1][inside] - 1e-6)


SHIPPED_FILES = sorted(p for p in glob.glob(os.path.join(SCENARIOS, '*.yaml'))
                       if not load_scenario(p).is_fleet)   # fleets: test_shipped_fleets_...
SHIPPED = [os.path.splitext(os.path.basename(p))[0] for p in SHIPPED_FILES]
FLEETS = sorted(p for p in glob.glob(os.path.join(SCENARIOS, '*.yaml')) if load_scenario(p).is_fleet)


@pytest.mark.parametrize('case', ['symmetric/' + n for n in sorted(SYMMETRIC)] + SHIPPED)
def test_production_backend_never_less_safe_than_ipopt(case):
    """Every shipped scenario and the symmetric encounters: wherever the IPOPT reference keeps
    the safety distance, so does the production back-end (5 mm tolerance); where IPOPT does not
    (a start inside the margin), qpOASES is no closer than it. Clearance beyond d_safe is not
    safety, so larger margins of either are not compared (head-on: 0.095 m vs 0.105 m; two
    crossers: 0.125 m vs 0.165 m)."""
    if case.startswith('symmetric/'):
        name = case.split('/', 1)[1]
        scenario = scenario_from_dict(dict(SYMMETRIC[name], name=name))
    else:
        scenario = load_scenario(os.path.join(SCENARIOS, case + '.yaml'))
    _, qp = run(scenario, solver='qpoases')
    _, nlp = run(scenario, solver='ipopt')
    assert qp['collisions'] <= nlp['collisions'], (qp, nlp)
    if nlp['min_clearance_m'] is not None:
        required = min(nlp['min_clearance_m'], scenario.controller.d_safe) - 0.005
        assert qp['min_clearance_m'] >= required, (qp['min_clearance_m'], nlp['min_clearance_m'])
    assert qp['reached'] or not nlp['reached']


def _wheel_speeds(u, r=0.04, lx=0.115, ly=0.135):
    """mecanum_base inverse kinematics (FL, FR, RL, RR) [rad/s] of body twists u (T, 3)."""
    vx, vy, wz = u[:, 0], u[:, 1], u[:, 2]
    k = lx + ly
    return np.column_stack([vx - vy - k * wz, vx + vy + k * wz, vx + vy - k * wz,
                            vx - vy + k * wz]) / r


@pytest.mark.parametrize('path', SHIPPED_FILES, ids=os.path.basename)
def test_paper_scenario_commands_never_rescaled_by_the_base(path):
    """Every shipped scenario, path-layer ones included: no command the base would rescale, and
    the goal reached (refused, for the one whose goal no collision-free path leads to)."""
    scenario = load_scenario(path)
    assert scenario.controller.input_set == 'both'
    log, metrics = run(scenario)
    speeds = _wheel_speeds(log.u[log.control_step])
    assert np.max(np.abs(speeds)) <= 20.0 + 1e-6
    assert metrics['reached'] == (scenario.name not in REFUSED_SCENARIOS)


@pytest.mark.parametrize('path', FLEETS, ids=os.path.basename)
def test_shipped_fleets_arrive_without_contact(path):
    """Every shipped fleet scenario offline (FleetSimulator, ideal feed, each robot's Navigator):
    every robot arrives, no robot-robot contact, no collision with an obstacle, within the
    issue's 30 s makespan."""
    from mecanum_nav.offline.fleet import FleetSimulator
    scenario = load_scenario(path)
    metrics = FleetSimulator(scenario).run()
    assert metrics['all_reached'], metrics
    assert metrics['robot_robot_collisions'] == 0 and metrics['min_robot_robot_clearance_m'] > 0.0
    assert all(m['collisions'] == 0 for m in metrics['robots'].values())
    assert metrics['makespan_s'] <= 30.0
