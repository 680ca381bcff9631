"""Parity: shipped scenarios end the same way offline (the navigator fed by simulated Marvelmind
through the bridge's and the tracker's cores) and through the whole node graph (sim.launch on a
ROS master of its own, judged by mission_monitor on ground truth).

The two loops share the navigator but not their random streams (sim_hedgehogs' noise is drawn in
another order than the offline feed's), the wheel dynamics (sim_base against the plant's
first-order lag) or their timing (ROS timers against fixed steps), so the tolerances are stated:
the same outcome (reached / refused / stalled / not reached), the same collision and margin
verdicts (clearance below d_safe - 5 mm), minimum clearance within ``CLEARANCE_TOLERANCE_M`` plus
``CLEARANCE_TOLERANCE_FRACTION`` of the offline clearance (a close call must agree to a few
centimetres; a wide dodge, whose width depends on when the noisy estimate shows the obstacle
coming, to a fifth of itself) and time to goal within ``TIME_TOLERANCE_S``.
"""
import math
import re

import pytest

from mecanum_nav.mission import run_outcome
from mecanum_nav.offline import graph_campaign
from mecanum_nav.offline.simulator import ClosedLoopSimulator
from mecanum_nav.runlog import compute_metrics
from mecanum_nav.scenario import load_scenario, scenario_path

SEED = 1
CLEARANCE_TOLERANCE_M = 0.03
CLEARANCE_TOLERANCE_FRACTION = 0.2
MARGIN_M = 0.005   # a margin violation: clearance below d_safe - this
TIME_TOLERANCE_S = 2.0
# (scenario, the outcome both loops must give)
CASES = [
    ('setpoint_static', 'reached'),   # the paper's controller, a static obstacle
    ('head_on', 'reached'),           # a moving obstacle tracked from its hedgehog
    ('u_trap', 'reached'),            # the path layer around seven posts
    ('cluttered_room', 'reached'),    # 12 obstacles for 8 controller slots
    ('sealed_wall', 'refused'),       # no collision-free path; 9 statics for 8 slots
]
INFLATED = re.compile(r'around (\d+) inflated obstacles')


def offline_run(name):
    scenario = load_scenario(name)
    simulator = ClosedLoopSimulator(scenario, feed='marvelmind', seed=SEED, commands=True)
    metrics = compute_metrics(simulator.run(), simulator.judged)
    return simulator.outcome(metrics), metrics, simulator.commands[-1].text


def graph_run(name, tmp_path):
    record = graph_campaign.run_graph_case(graph_campaign.scenario_task(
        scenario_path(name), str(tmp_path / name), seed=SEED))
    assert record['error'] is None, record['error']
    mission = graph_campaign.read_mission(record)
    outcome = run_outcome(bool(record['reached']), mission.get('final_mode', ''),
                          mission.get('final_status', ''))
    return outcome, record, mission.get('final_status', '')


@pytest.mark.parametrize('name,expected', CASES, ids=[c[0] for c in CASES])
def test_offline_and_graph_end_the_same_way(name, expected, tmp_path, graph_ready):
    offline_outcome, offline, offline_text = offline_run(name)
    graph_outcome, graph, graph_text = graph_run(name, tmp_path)
    assert offline_outcome == graph_outcome == expected, (offline_text, graph_text)
    assert (offline['collisions'] > 0) == (graph['collisions'] > 0)
    if offline['min_clearance_m'] is not None:
        limit = load_scenario(name).controller.d_safe - MARGIN_M
        assert (offline['min_clearance_m'] < limit) == (graph['min_clearance_m'] < limit)
        assert graph['min_clearance_m'] == pytest.approx(
            offline['min_clearance_m'], abs=CLEARANCE_TOLERANCE_M + CLEARANCE_TOLERANCE_FRACTION *
            abs(offline['min_clearance_m']))
    if expected == 'reached':
        assert graph['time_to_goal_s'] == pytest.approx(offline['time_to_goal_s'],
                                                        abs=TIME_TOLERANCE_S)
    if expected == 'refused':
        # both loops planned around the same obstacle set: every static obstacle of the scenario
        counts = [int(INFLATED.search(text).group(1)) for text in (offline_text, graph_text)]
        assert counts[0] == counts[1] == len(load_scenario(name).static_obstacles)
        assert not math.isnan(graph['min_clearance_m'])
