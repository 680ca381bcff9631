"""SpeedPid: hand-computed steps, derivative on the measurement, output clamp, anti-windup."""
import pytest

from pid import SpeedPid


def test_feed_forward_plus_pi_steps_by_hand():
    pid = SpeedPid(kp=0.2, ki=1.0, kd=0.0, kf=0.1, output_limit=1.0)
    # ff 0.1*2 + p 0.2*(2-1) + i 1.0*1*0.1
    assert pid.update(2.0, 1.0, 0.1) == pytest.approx(0.5)
    # ff 0.2 + p 0.2*0.5 + i (0.1 + 1.0*0.5*0.1)
    assert pid.update(2.0, 1.5, 0.1) == pytest.approx(0.45)
    assert pid.integral == pytest.approx(0.15)


def test_derivative_acts_on_the_measurement_not_on_target_changes():
    pid = SpeedPid(kp=0.0, ki=0.0, kd=0.01, kf=0.0, output_limit=1.0)
    assert pid.update(0.0, 1.0, 0.1) == 0.0          # no previous measurement yet
    assert pid.update(5.0, 1.0, 0.1) == 0.0          # target jumps: no kick
    # the measurement rises by 1 in 0.1 s: -kd * 10
    assert pid.update(5.0, 2.0, 0.1) == pytest.approx(-0.1)


@pytest.mark.parametrize('error, expected', [(10.0, 0.8), (-10.0, -0.8), (1.0, 0.5)])
def test_output_is_clamped_to_the_limit(error, expected):
    pid = SpeedPid(kp=0.5, ki=0.0, kd=0.0, kf=0.0, output_limit=0.8)
    assert pid.update(error, 0.0, 0.01) == pytest.approx(expected)


def test_no_windup_while_saturated_and_immediate_recovery():
    pid = SpeedPid(kp=0.05, ki=1.0, kd=0.0, kf=0.0, output_limit=1.0)
    for _ in range(100):   # an unreachable target: 10 s saturated
        assert pid.update(100.0, 0.0, 0.1) == 1.0
    assert pid.integral == 0.0
    # The target drops below the speed: without anti-windup the integral (1000) would keep
    # the output at +1 for a long time; here it goes negative at once.
    assert pid.update(1.0, 1.5, 0.1) == pytest.approx(0.05 * -0.5 + 1.0 * -0.5 * 0.1)


def test_integral_alone_never_exceeds_the_limit():
    pid = SpeedPid(kp=0.0, ki=1.0, kd=0.0, kf=0.0, output_limit=1.0)
    for _ in range(10):
        pid.update(1.0, 0.0, 1.0)
    assert pid.integral == 1.0
    assert pid.update(0.0, 0.1, 1.0) == pytest.approx(0.9)   # one step of -0.1 * 1 s


def test_integration_that_pulls_out_of_saturation_is_kept():
    pid = SpeedPid(kp=1.0, ki=1.0, kd=0.0, kf=1.0, output_limit=1.0)
    pid.integral = 0.5
    # Saturated high (ff 3 + p -0.2 + i 0.4 = 3.2) but the error is negative: integrating it
    # moves the output back towards the limit, so it is kept.
    assert pid.update(3.0, 3.2, 0.5) == 1.0
    assert pid.integral == pytest.approx(0.4)


def test_reset_forgets_integral_and_measurement():
    pid = SpeedPid(kp=0.0, ki=1.0, kd=0.01, kf=0.0, output_limit=1.0)
    pid.update(1.0, 0.0, 0.1)
    pid.reset()
    assert pid.integral == 0.0
    assert pid.update(0.0, 5.0, 0.1) == pytest.approx(-0.5)   # integral only: no derivative


def test_rejects_a_non_positive_limit():
    with pytest.raises(ValueError):
        SpeedPid(1.0, 0.0, 0.0, 0.0, 0.0)
