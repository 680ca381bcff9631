"""Unit tests of the wheel odometry and the simulated wheels (ROS-free)."""
import math

import numpy as np
import pytest

from mecanum_base.kinematics import MecanumGeometry, inverse_kinematics
from mecanum_base.odometry import OdometryNoise, WheelOdometry
from mecanum_base.sim.wheel_sim import WheelSimSettings, WheelSimulator

# The paper platform's numbers, written out: the expectations below are computed from them.
GEOM = MecanumGeometry(wheel_radius_m=0.04, half_wheelbase_m=0.115, half_track_m=0.135,
                       max_wheel_speed_rad_s=20.0, max_wheel_accel_rad_s2=0.0)
QUIET = OdometryNoise(position_variance_per_m=0.0, yaw_variance_per_rad=0.0,
                      yaw_variance_per_m=0.0, linear_velocity_variance=0.0,
                      angular_velocity_variance=0.0)


def wheels(time_constant_s=0.05, max_wheel_speed_rad_s=20.0, process_noise_std_rad_s=0.0,
           seed=0):
    return WheelSimSettings(time_constant_s=time_constant_s,
                            max_wheel_speed_rad_s=max_wheel_speed_rad_s,
                            process_noise_std_rad_s=process_noise_std_rad_s,
                            encoder_noise_std_rad_s=0.0, seed=seed)


def test_odometry_strafe_from_speeds():
    odo = WheelOdometry(GEOM, QUIET)
    wheels = inverse_kinematics(GEOM, 0.0, 0.2, 0.0)
    for _ in range(50):
        odo.update(wheels, 0.02)
    assert (odo.x, odo.y, odo.theta) == pytest.approx((0.0, 0.2, 0.0), abs=1e-12)
    np.testing.assert_allclose(odo.twist, [0.0, 0.2, 0.0], atol=1e-12)


def test_odometry_prefers_angle_increments_over_speeds():
    odo = WheelOdometry(GEOM, QUIET)
    forward = inverse_kinematics(GEOM, 0.1, 0.0, 0.0)   # 2.5 rad/s per wheel
    odo.update(np.zeros(4), 0.1, wheel_angles=np.zeros(4))
    # The speeds say "standing", the angles say 0.25 rad per wheel in 0.1 s: 0.01 m forward.
    odo.update(np.zeros(4), 0.1, wheel_angles=forward * 0.1)
    assert odo.x == pytest.approx(0.01)
    assert odo.y == pytest.approx(0.0)


def test_odometry_covariance_grows_with_distance_and_rotation():
    noise = OdometryNoise(position_variance_per_m=0.01, yaw_variance_per_rad=0.1,
                          yaw_variance_per_m=0.0, linear_velocity_variance=0.0,
                          angular_velocity_variance=0.0)
    odo = WheelOdometry(GEOM, noise)
    odo.update(inverse_kinematics(GEOM, 0.5, 0.0, 0.0), 2.0)      # 1 m
    odo.update(inverse_kinematics(GEOM, 0.0, 0.0, 1.0), 0.5)      # 0.5 rad
    cov = np.array(odo.pose_covariance()).reshape(6, 6)
    assert cov[0, 0] == pytest.approx(0.01) and cov[1, 1] == pytest.approx(0.01)
    assert cov[5, 5] == pytest.approx(0.05)


def test_wheel_lag_is_exact_first_order():
    sim = WheelSimulator(GEOM, wheels(time_constant_s=0.1))
    sim.set_command([5.0, 5.0, 5.0, 5.0])
    sim.step(0.1)
    assert sim.wheel_speeds[0] == pytest.approx(5.0 * (1 - math.exp(-1.0)))
    # Mean speed over the step: c (1 - tau/dt (1 - e^-1)), so the angle is that times dt.
    assert sim.wheel_angles[0] == pytest.approx(5.0 * (0.1 - 0.1 * (1 - math.exp(-1.0))))


def test_wheel_speed_limit_clips_command():
    sim = WheelSimulator(GEOM, wheels(time_constant_s=0.0, max_wheel_speed_rad_s=3.0))
    sim.set_command([10.0, -10.0, 1.0, 0.0])
    sim.step(0.01)
    np.testing.assert_allclose(sim.wheel_speeds, [3.0, -3.0, 1.0, 0.0])


def test_strafe_pulse_moves_exactly_commanded_distance_once_lag_settles():
    # A 1 s pulse through a first-order lag moves as far as the pulse once the wheels stop.
    sim = WheelSimulator(GEOM, wheels(time_constant_s=0.05),
                         x0=0.5, y0=0.3, theta0=math.pi / 2)
    sim.set_command(inverse_kinematics(GEOM, 0.0, 0.2, 0.0))
    for _ in range(100):
        sim.step(0.01)
    sim.set_command(None)
    for _ in range(100):
        sim.step(0.01)
    # Heading +y in the map, body-left is map -x.
    assert sim.x == pytest.approx(0.3, abs=1e-6)
    assert sim.y == pytest.approx(0.3, abs=1e-9)
    assert sim.theta == pytest.approx(math.pi / 2, abs=1e-12)


def test_rotation_in_place_and_full_turn():
    sim = WheelSimulator(GEOM, wheels(time_constant_s=0.0))
    sim.set_command(inverse_kinematics(GEOM, 0.0, 0.0, math.pi / 2))
    for _ in range(100):
        sim.step(0.01)
    assert sim.theta == pytest.approx(math.pi / 2)
    assert math.hypot(sim.x, sim.y) == pytest.approx(0.0, abs=1e-12)


def test_seeded_noise_repeats_and_differs_between_seeds():
    def run(seed):
        sim = WheelSimulator(GEOM, wheels(process_noise_std_rad_s=0.5, seed=seed))
        sim.set_command(inverse_kinematics(GEOM, 0.2, 0.0, 0.0))
        for _ in range(50):
            sim.step(0.01)
        return sim.x, sim.y
    assert run(1) == run(1)
    assert run(1) != run(2)
