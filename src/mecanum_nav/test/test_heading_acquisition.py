"""Unit tests of the heading-acquisition move: the heading-independent clearance check and the
move's states (drive, finish, wait, give up, blocked)."""
import pytest

from mecanum_nav.heading_acquisition import AcquisitionSettings, HeadingAcquisition, disc_is_clear
from mecanum_nav.obstacles import ObstacleState

ARENA = (-0.5, 2.5, -0.5, 2.5)
R, D = 0.235, 0.03


def test_disc_clear_in_open_arena():
    assert disc_is_clear((1.0, 1.0), 0.4, 4.0, [], R, D, ARENA, 0.05)


def test_disc_touching_the_arena_edge_is_not_clear():
    # The arena bounds the robot's centre (the robot radius is already in it): the move's reach
    # plus the margin must fit. At x = -0.04: -0.04 - 0.4 - 0.05 = -0.49 > -0.5, clear; at
    # x = -0.06: -0.51 < -0.5, not (the old check also shrank by the radius: not clear below 0.2).
    assert disc_is_clear((-0.04, 1.0), 0.4, 4.0, [], R, D, ARENA, 0.05)
    assert not disc_is_clear((-0.06, 1.0), 0.4, 4.0, [], R, D, ARENA, 0.05)
    assert disc_is_clear((2.04, 1.0), 0.4, 4.0, [], R, D, ARENA, 0.05)
    assert not disc_is_clear((2.06, 1.0), 0.4, 4.0, [], R, D, ARENA, 0.05)


def test_static_obstacle_distance_decides():
    # need = 0.4 + 0.235 + 0.1 + 0.03 + 0.05 = 0.815 m from the centre, in any direction.
    ob = [ObstacleState(x=1.0, y=1.82, radius=0.1)]
    assert disc_is_clear((1.0, 1.0), 0.4, 4.0, ob, R, D, ARENA, 0.05)
    ob = [ObstacleState(x=1.8, y=1.0, radius=0.1)]
    assert not disc_is_clear((1.0, 1.0), 0.4, 4.0, ob, R, D, ARENA, 0.05)


def test_moving_obstacle_is_predicted_over_the_move():
    # 2.0 m away now, approaching at 0.3 m/s: 0.8 m away after 4 s, inside 0.815 m.
    ob = [ObstacleState(x=1.0, y=3.0, vx=0.0, vy=-0.3, radius=0.1)]
    arena = (-0.5, 2.5, -0.5, 3.5)
    assert not disc_is_clear((1.0, 1.0), 0.4, 4.0, ob, R, D, arena, 0.05)
    assert disc_is_clear((1.0, 1.0), 0.4, 2.0, ob, R, D, arena, 0.05)


def run(acq, t, x, obstacles=()):
    return acq.command(t, (x, 1.0), list(obstacles), R, D, ARENA)


def test_move_drives_forward_until_the_distance_then_waits_then_retries_then_gives_up():
    acq = HeadingAcquisition(AcquisitionSettings(speed_m_s=0.1, distance_m=0.4, wait_s=1.0,
                                                 attempts=2))
    assert run(acq, 0.0, 1.0) == (0.1, 0.0, 0.0)
    assert 'move 1' in acq.reason
    assert run(acq, 2.0, 1.2) == (0.1, 0.0, 0.0)
    assert run(acq, 4.0, 1.4) is None and 'done' in acq.reason      # 0.4 m driven
    assert run(acq, 4.5, 1.4) is None                               # waiting for the estimate
    assert run(acq, 5.1, 1.4) == (0.1, 0.0, 0.0) and 'move 2' in acq.reason
    assert run(acq, 9.1, 1.0) is None                               # second move done
    assert run(acq, 10.2, 1.0) is None and 'no heading after 2' in acq.reason


def test_blocked_before_moving_is_not_an_attempt_and_reset_forgets():
    acq = HeadingAcquisition(AcquisitionSettings(attempts=1))
    blocker = [ObstacleState(x=1.5, y=1.0, radius=0.1)]
    assert run(acq, 0.0, 1.0, blocker) is None and 'no room' in acq.reason
    assert acq.attempts == 0
    assert run(acq, 1.5, 1.0) == (0.1, 0.0, 0.0)
    acq.reset()
    assert acq.attempts == 0 and acq.state == 'idle'


@pytest.mark.parametrize('driven', [0.0, 0.2])
def test_obstacle_arriving_mid_move_ends_it(driven):
    acq = HeadingAcquisition()
    assert run(acq, 0.0, 1.0) is not None
    blocker = [ObstacleState(x=1.6, y=1.0, radius=0.1)]
    assert run(acq, 1.0, 1.0 + driven, blocker) is None
    assert 'no room' in acq.reason
