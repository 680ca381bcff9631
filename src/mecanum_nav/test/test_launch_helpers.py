"""Unit tests of the launch helper that hands scenario values to launch files."""
import math

import pytest

from mecanum_nav.offline.launch_helpers import scenario_value, scenario_value_main
from mecanum_nav.scenario import load_scenario


def test_start_pose_and_duration_of_a_shipped_scenario():
    scenario = load_scenario('square_static_moving')
    assert scenario_value('square_static_moving', 'start_x') == float(scenario.start[0])
    assert scenario_value('square_static_moving', 'start_yaw') == float(scenario.start[2])
    assert scenario_value('square_static_moving', 'duration') == pytest.approx(scenario.duration)
    assert scenario_value('square_static_moving', 'name') == 'square_static_moving'


def test_user_file_and_errors(tmp_path, capsys):
    path = tmp_path / 'mine.yaml'
    path.write_text('name: mine\nstart: [0.5, -0.25, 1.0]\ngoal: [2.0, 2.0, 0.0]\nduration: 20\n')
    assert scenario_value(str(path), 'start_y') == -0.25
    assert math.isclose(scenario_value(str(path), 'start_yaw'), 1.0)
    assert scenario_value_main([str(path), 'start_x']) == 0
    assert capsys.readouterr().out.strip() == '0.5'
    assert scenario_value_main(['no_such_scenario', 'start_x']) == 1
    assert 'no_such_scenario' in capsys.readouterr().err
    assert scenario_value_main([str(path), 'colour']) == 1
    assert "unknown field 'colour'" in capsys.readouterr().err
    assert scenario_value_main([]) == 2


def test_localisation_timeout_covers_three_missed_fixes_but_not_less_than_0_2_s():
    from mecanum_nav.offline.launch_helpers import localisation_timeout_s
    assert localisation_timeout_s(1) == pytest.approx(0.2)         # 3 x 1/16 s = 0.1875 < 0.2
    assert localisation_timeout_s(2) == pytest.approx(0.375)       # 3 x 2/16 s
    assert localisation_timeout_s(4) == pytest.approx(0.75)        # 3 x 4/16 s
    assert localisation_timeout_s(1, total_rate_hz=8.0) == pytest.approx(0.375)
    with pytest.raises(ValueError):
        localisation_timeout_s(0)
    # robot + three moving obstacles share the 16 Hz system in setpoint_moving
    assert scenario_value('setpoint_moving', 'localisation_timeout_s') == pytest.approx(0.75)
    assert scenario_value('setpoint_free', 'localisation_timeout_s') == pytest.approx(0.2)
