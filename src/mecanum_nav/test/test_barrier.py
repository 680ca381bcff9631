"""Barrier values, gradients, obstacle prediction and D-CBF residuals by hand."""
import numpy as np
import pytest

from mecanum_nav.barrier import (barrier, barrier_along, barrier_gradient, dcbf_residual,
                                 predict_obstacles)


def test_barrier_value_by_hand():
    # ||(1,2)-(0.4,1.2)||^2 = 0.36 + 0.64 = 1.0; safety radius 0.235 + 0.05 + 0.03 = 0.315.
    h = barrier([1.0, 2.0, 0.7], [0.4, 1.2], 0.315)
    assert h == pytest.approx(1.0 - 0.315 ** 2, abs=1e-12)


def test_barrier_zero_on_safety_circle_negative_inside():
    assert barrier([0.5, 0.0], [0.0, 0.0], 0.5) == pytest.approx(0.0, abs=1e-15)
    assert barrier([0.0, 0.0], [0.0, 0.0], 0.5) == pytest.approx(-0.25)


def test_barrier_gradient_by_hand_and_finite_difference():
    p, o = np.array([1.0, 2.0]), np.array([0.4, 1.2])
    np.testing.assert_allclose(barrier_gradient(p, o), [1.2, 1.6])
    eps = 1e-6
    fd = [(barrier(p + eps * e, o, 0.3) - barrier(p - eps * e, o, 0.3)) / (2 * eps)
          for e in np.eye(2)]
    np.testing.assert_allclose(fd, [1.2, 1.6], atol=1e-8)


def test_predict_obstacles_constant_velocity():
    pred = predict_obstacles([[1.0, 0.0], [0.0, 0.0]], [[0.1, -0.2], [0.0, 0.0]], 0.1, 3)
    assert pred.shape == (3, 2, 2)
    np.testing.assert_allclose(pred[:, 0], [[1.0, 0.0], [1.01, -0.02], [1.02, -0.04]])
    np.testing.assert_allclose(pred[:, 1], 0.0)


def test_barrier_along_moving_obstacle_by_hand():
    X = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    h = barrier_along(X, [[1.0, 0.0]], [[-1.0, 0.0]], [0.5], 0.1)
    # k = 0: obstacle at 1.0 -> 1 - 0.25; k = 1: obstacle at 0.9 -> 0.81 - 0.25.
    np.testing.assert_allclose(h[:, 0], [0.75, 0.56])


def test_dcbf_residual_by_hand():
    h = np.array([[1.0], [0.95], [0.9]])
    r = dcbf_residual(h, 0.1)
    np.testing.assert_allclose(r[:, 0], [0.95 - 0.9, 0.9 - 0.855])
    r_dc = dcbf_residual(h, 1.0)  # gamma = 1: h(x_{k+1}) >= 0
    np.testing.assert_allclose(r_dc[:, 0], [0.95, 0.9])
    r_w = dcbf_residual(h, 0.1, decay=np.array([[0.5], [2.0]]))
    np.testing.assert_allclose(r_w[:, 0], [0.95 - 0.45, 0.9 - 1.71])
    assert dcbf_residual(h, 0.1, horizon=1).shape == (1, 1)
