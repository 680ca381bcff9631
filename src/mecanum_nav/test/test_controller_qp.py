"""The SCP-QP back-end's building blocks against independent references: the closed-form
condensing Jacobian against CasADi AD, and the CasADi QP-data Function against the numpy version."""
import casadi as ca
import numpy as np
import pytest

from mecanum_nav.controller.mpc import MpcController

from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.controller.backend import pack_parameters, symbolic_step
from mecanum_nav.barrier import predicted_safety_radii
from mecanum_nav.model import rollout
from mecanum_nav.controller.qp import build_qp_data_function


def condensed_jacobian(x0, U_bar, Ts):
    """X_bar (N+1, 3), the exact rollout of U_bar from x0, and S = dX/dU (N+1, 3, N, 3)."""
    U_bar = np.asarray(U_bar, dtype=float).reshape(-1, 3)
    N = U_bar.shape[0]
    X_bar = rollout(x0, U_bar, Ts)
    phi = X_bar[:N, 2] + 0.5 * Ts * U_bar[:, 2]   # each step's midpoint heading (model.rollout)
    c, s = np.cos(phi), np.sin(phi)
    S = np.zeros((N + 1, 3, N, 3))
    later = np.tril(np.ones((N + 1, N)), -1).astype(bool)  # later[i, m]: m < i
    # Position of step i w.r.t. the linear inputs of step m < i: Ts R2(theta_m).
    S[:, 0, :, 0] = np.where(later, Ts * c[None, :], 0.0)
    S[:, 0, :, 1] = np.where(later, -Ts * s[None, :], 0.0)
    S[:, 1, :, 0] = np.where(later, Ts * s[None, :], 0.0)
    S[:, 1, :, 1] = np.where(later, Ts * c[None, :], 0.0)
    # omega_l turns every later heading by Ts, which rotates the later displacements, and its
    # own step's displacement by Ts / 2.
    dxy = np.column_stack([-s * U_bar[:, 0] - c * U_bar[:, 1], c * U_bar[:, 0] - s * U_bar[:, 1]])
    cum = np.vstack([np.zeros((1, 2)), np.cumsum(Ts * Ts * dxy, axis=0)])  # (N+1, 2)
    offset = 0.5 * (cum[:-1] + cum[1:])                                      # (N, 2)
    for d in range(2):
        S[:, d, :, 2] = np.where(later, cum[:, d][:, None] - offset[:, d][None, :], 0.0)
    S[:, 2, :, 2] = np.where(later, Ts, 0.0)
    return X_bar, S


def qp_matrices(backend, x0, x_ref, obstacle_rows, gamma_eff, settings, U_bar, w_bar,
                previous_input=(0.0, 0.0, 0.0)):
    """Dense H, g, A, lba, uba of the back-end's QP linearised around U_bar (and w_bar for
    'decay'), in plain numpy and in U (not U - U_bar): the readable reference the CasADi data
    Function is tested against."""
    N, M, K, Ts = backend.N, backend.M, backend.K, backend.Ts
    z, rows_layout = backend.z_layout, backend.rows
    n_u = z.num_inputs
    X_bar, S4 = condensed_jacobian(x0, U_bar.reshape(N, 3), Ts)
    S = S4.reshape(3 * (N + 1), n_u)
    u_bar = U_bar.reshape(-1)
    H = np.zeros((z.size, z.size))
    g = np.zeros(z.size)
    # Tracking: e = X_lin - x_ref = c + S U with c = X_bar - x_ref - S U_bar.
    weights = np.concatenate([np.tile(settings.Q, N), settings.Q_terminal])
    c = (X_bar - x_ref).reshape(-1) - S @ u_bar
    WS = S * weights[:, None]
    H[z.inputs, z.inputs] = S.T @ WS
    # Levenberg-Marquardt style proximal term sum_i rho_i (U_i - U_bar_i)^2 with rho_i a
    # fraction of the Hessian diagonal: keeps each iterate where the linearisation is good
    # (a trust region, scale-free) and vanishes at the SCP fixed point.
    diag = np.arange(z.inputs.start, z.inputs.stop)
    H[diag, diag] += np.tile(settings.R, N)
    rho = settings.scp_proximal_weight * H[diag, diag] + settings.scp_proximal_floor
    H[diag, diag] += 2.0 * rho
    g[z.inputs] = WS.T @ c - 2.0 * rho * u_bar
    idx = np.arange(z.slacks.start, z.slacks.stop)
    H[idx, idx] = 2.0 * settings.slack_weight
    g[idx] = settings.slack_linear_weight
    H[z.arena_slack_index, z.arena_slack_index] = 2.0 * settings.arena_slack_weight
    g[z.arena_slack_index] = settings.arena_slack_weight
    idx = np.arange(z.decay.start, z.decay.stop)
    H[idx, idx] = 2.0 * settings.P_w
    g[idx] = -2.0 * settings.P_w

    A = np.zeros((rows_layout.size, z.size))
    lba = np.zeros(rows_layout.size)
    uba = np.full(rows_layout.size, np.inf)
    if M:
        rows = obstacle_rows
        k = np.arange(K + 1, dtype=float)[:, None]
        ox = rows[None, :, 0] + k * Ts * rows[None, :, 2]          # (K+1, M)
        oy = rows[None, :, 1] + k * Ts * rows[None, :, 3]
        dx = X_bar[:K + 1, 0:1] - ox
        dy = X_bar[:K + 1, 1:2] - oy
        radius = predicted_safety_radii(settings.robot_radius + settings.d_safe + rows[:, 4],
                                        rows[:, 6], Ts, K + 1, settings.max_velocity_inflation)
        h_bar = dx * dx + dy * dy - radius * radius                  # (K+1, M)
        S_pos = S4[:K + 1, 0:2].reshape(K + 1, 2, n_u)
        a = 2.0 * (dx[:, :, None] * S_pos[:, None, 0, :] + dy[:, :, None] * S_pos[:, None, 1, :])
        b = h_bar - a @ u_bar                                          # hlin_k = a_k U + b_k
        enabled = rows[None, :, 5]
        one_minus_gamma = 1.0 - gamma_eff
        dcbf = np.arange(rows_layout.dcbf.start, rows_layout.dcbf.stop)
        if backend.decay:
            wb = w_bar.reshape(K, M)
            coef = a[1:] - (one_minus_gamma * wb)[:, :, None] * a[:-1]
            const = b[1:] - one_minus_gamma * wb * b[:-1] + one_minus_gamma * wb * h_bar[:-1]
            decay_columns = [z.decay_index(kk, j) for kk in range(K) for j in range(M)]
            A[dcbf, decay_columns] = -(one_minus_gamma * h_bar[:-1] * enabled).reshape(-1)
        else:
            coef = a[1:] - one_minus_gamma * a[:-1]
            const = b[1:] - one_minus_gamma * b[:-1]
        A[dcbf, z.inputs.start:z.inputs.stop] = (coef * enabled[:, :, None]).reshape(K * M, n_u)
        slack_columns = [z.slack_index(kk, j) for kk in range(K) for j in range(M)]
        A[dcbf, slack_columns] = 1.0
        lba[dcbf] = -(const * enabled).reshape(-1)
    # Arena: sign * x_lin + arena_slack >= sign * bound.
    arena = settings.arena
    bound = np.array([arena[0], -arena[1], arena[2], -arena[3]])
    rows_a = np.arange(rows_layout.arena.start, rows_layout.arena.stop)
    arena_sign = np.tile([1.0, -1.0, 1.0, -1.0], N)     # +x, -x, +y, -y per step
    lin_rows = 3 * np.repeat(np.arange(1, N + 1), 4) + np.tile([0, 0, 1, 1], N)
    S_rows = S[lin_rows]
    x_lin0 = X_bar.reshape(-1)[lin_rows] - S_rows @ u_bar
    A[rows_a, z.inputs.start:z.inputs.stop] = arena_sign[:, None] * S_rows
    A[rows_a, z.arena_slack_index] = 1.0
    lba[rows_a] = np.tile(bound, N) - arena_sign * x_lin0
    # Wheel polytope: |W u_k| <= r w_max per wheel, W from the inverse kinematics.
    if rows_layout.wheels.stop > rows_layout.wheels.start:
        W = settings.wheel_rows()
        for k in range(N):
            wheel_rows = [rows_layout.wheel_row(k, i) for i in range(4)]
            A[wheel_rows, z.input_index(k, 0):z.input_index(k, 0) + 3] = W
            lba[wheel_rows] = -settings.rim_speed_limit
            uba[wheel_rows] = settings.rim_speed_limit
    # Wheel-speed rate: |W (u_k - u_{k-1})| <= r a_max / base_rate_hz, u_{-1} the previous input.
    if rows_layout.rate.stop > rows_layout.rate.start:
        W, limit = settings.wheel_rows(), settings.wheel_rate_limit
        previous = np.asarray(previous_input, dtype=float)
        for k in range(N):
            rate_rows = [rows_layout.rate_row(k, i) for i in range(4)]
            A[rate_rows, z.input_index(k, 0):z.input_index(k, 0) + 3] = W
            if k:
                A[rate_rows, z.input_index(k - 1, 0):z.input_index(k - 1, 0) + 3] = -W
            offset = W @ previous if k == 0 else 0.0
            lba[rate_rows] = -limit + offset
            uba[rate_rows] = limit + offset
    return H, g, A, lba, uba


def test_condensed_jacobian_matches_casadi_ad():
    N, Ts = 7, 0.1
    rng = np.random.default_rng(0)
    x0, U = rng.normal(size=3), rng.normal(size=(N, 3))
    u = ca.SX.sym('u', 3 * N)
    X = [ca.DM(x0)]
    for k in range(N):
        X.append(symbolic_step(X[-1], u[3 * k:3 * k + 3], Ts))
    J = ca.Function('J', [u], [ca.jacobian(ca.vertcat(*X), u)])(U.reshape(-1)).full()
    X_bar, S = condensed_jacobian(x0, U, Ts)
    np.testing.assert_allclose(S.reshape(3 * (N + 1), 3 * N), J, atol=1e-14)
    np.testing.assert_allclose(X_bar.reshape(-1), np.array(ca.vertcat(
        *[ca.Function('x', [u], [x])(U.reshape(-1)) for x in X])).reshape(-1), atol=1e-14)


@pytest.mark.parametrize('relaxation', ['slack', 'decay'])
def test_qp_data_function_matches_numpy_reference(relaxation):
    N, K, M = 9, 6, 3
    # With a wheel acceleration limit configured (the shipped robot has none): the rate rows too.
    s = ControllerSettings(N=N, cbf_horizon=K, max_obstacles=M, relaxation=relaxation,
                           max_wheel_accel=60.0).validate()
    backend = MpcController(s)._backend
    rng = np.random.default_rng(2)
    rows = np.column_stack([rng.uniform(0, 2, (M, 2)), rng.normal(0, 0.1, (M, 2)),
                            rng.uniform(0.05, 0.1, M), [1.0, 0.0, 1.0], [0.0, 0.3, 1.5]])
    x0, x_ref = np.array([0.3, 0.2, 0.5]), rng.normal(size=(N + 1, 3))
    u_bar = rng.normal(0, 0.2, 3 * N)
    w_bar = rng.uniform(0.5, 1.5, K * M) if relaxation == 'decay' else np.zeros(0)
    p = pack_parameters(backend.layout, x0, x_ref, rows, 0.1, s)
    previous = np.array([0.1, -0.05, 0.3])
    p[backend.layout.slices['previous_input']] = previous
    H, g, A, lba, uba = qp_matrices(backend, x0, x_ref, rows, 0.1, s, u_bar, w_bar, previous)
    assert s.uses_wheel_rate_limit
    f = build_qp_data_function(N, K, M, s.Ts, relaxation == 'decay', backend.layout, wheels=True,
                               rate=True)
    Hs, gs, As, lbas, ubas = (np.array(ca.densify(v)) for v in f(p, u_bar, w_bar))
    # The Function works in delta = U - U_bar; the numpy reference in U.
    n_u = 3 * N
    np.testing.assert_allclose(Hs, H, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(As, A, atol=1e-12)
    np.testing.assert_allclose(gs.reshape(-1)[:n_u] - H[:n_u, :n_u] @ u_bar, g[:n_u], atol=1e-8)
    np.testing.assert_allclose(gs.reshape(-1)[n_u:], g[n_u:], atol=1e-8)
    np.testing.assert_allclose(lbas.reshape(-1) + A[:, :n_u] @ u_bar, lba, atol=1e-10)
    np.testing.assert_allclose(ubas.reshape(-1) + A[:, :n_u] @ u_bar, uba, atol=1e-10)
    assert np.sum(np.isfinite(uba)) == 8 * N  # the wheel and rate rows are the two-sided ones


def test_first_dcbf_step_never_optimistic():
    # x_1 is linear in u_0 and h convex: whatever the linearisation point, the k = 0 row of the QP
    # implies the nonlinear inequality. Check it on the returned plans of a cold first step.
    from mecanum_nav.obstacles import ObstacleState
    c = MpcController(ControllerSettings(max_iterations=1))
    res = c.step([0.0, 0.0, 0.0], np.tile([2.0, 1.0, 0.0], (21, 1)), [ObstacleState(0.5, 0.1)])
    assert res.success and res.dcbf_residual[0, 0] >= -1e-7


@pytest.mark.parametrize('relaxation', ['slack', 'decay'])
def test_post_function_matches_numpy_references(relaxation):
    # The SCP loop reads the rollout, residuals, barrier and cost of a QP solution from one CasADi
    # Function; they must equal model.rollout, slot_residuals and numeric_cost.
    from mecanum_nav.model import rollout
    from mecanum_nav.controller.backend import numeric_cost, slot_residuals
    from mecanum_nav.controller.qp import PostLayout, build_post_function
    N, K, M, Ts = 8, 5, 3, 0.1
    s = ControllerSettings(N=N, cbf_horizon=K, max_obstacles=M, relaxation=relaxation).validate()
    layout = MpcController(s)._backend.layout
    rng = np.random.default_rng(5)
    rows = np.column_stack([rng.uniform(0, 1, (M, 2)), rng.normal(0, 0.1, (M, 2)),
                            rng.uniform(0.05, 0.1, M), [1.0, 0.0, 1.0], [0.0, 0.4, 2.0]])
    x0, x_ref = np.array([0.3, 0.2, 0.5]), rng.normal(size=(N + 1, 3))
    gamma, inflation = 0.2, s.robot_radius + s.d_safe
    p = pack_parameters(layout, x0, x_ref, rows, gamma, s)
    n_w = K * M if relaxation == 'decay' else 0
    u_bar = rng.normal(0, 0.2, 3 * N)
    z = rng.normal(0, 0.2, 3 * N + 2 * M + 1 + n_w)
    z[3 * N:3 * N + 2 * M] = [0.01, -0.02, 0.0, 0.03, 0.0, 0.0]
    z[3 * N + 2 * M] = 0.004
    umax = np.tile([0.26, 0.26, 1.8], N)
    f = build_post_function(N, K, M, Ts, relaxation == 'decay', layout)
    out = f(p, u_bar, z, umax).full().reshape(-1)
    lay = PostLayout(N, K, M, n_w)
    U = np.clip(u_bar + z[:3 * N], -umax, umax).reshape(N, 3)
    slack = np.maximum(np.maximum(z[3 * N:3 * N + M], z[3 * N + M:3 * N + 2 * M]), 0.0)
    decay = np.clip(z[3 * N + 2 * M + 1:], 0.0, 1.0).reshape(K, M) if n_w else None
    X = rollout(x0, U, Ts)
    r, h = slot_residuals(X, rows, inflation, gamma, Ts, K, decay, return_barrier=True,
                          max_inflation=s.max_velocity_inflation)
    np.testing.assert_allclose(out[lay.U], U.reshape(-1), atol=1e-15)
    np.testing.assert_allclose(out[lay.slack], slack, atol=1e-15)
    assert out[lay.arena_slack][0] == pytest.approx(0.004)
    np.testing.assert_allclose(out[lay.X], X.reshape(-1), atol=1e-13)
    np.testing.assert_allclose(out[lay.h], h.reshape(-1), atol=1e-13)
    np.testing.assert_array_equal(np.isinf(out[lay.r]), np.isinf(r.reshape(-1)))
    finite = np.isfinite(r.reshape(-1))
    np.testing.assert_allclose(out[lay.r][finite], r.reshape(-1)[finite], atol=1e-13)
    violation = max(float(np.max(-r - slack[None, :])), 0.0)
    assert out[lay.violation][0] == pytest.approx(violation, abs=1e-13)
    assert out[lay.step][0] == pytest.approx(np.max(np.abs(U.reshape(-1) - u_bar)), abs=1e-15)
    true_slack = np.maximum(slack, np.max(-r, axis=0, initial=0.0))
    merit = numeric_cost(X, U, x_ref, s, true_slack, 0.004, decay)
    assert out[lay.merit][0] == pytest.approx(merit, rel=1e-12)
    tracking = numeric_cost(X, U, x_ref, s, np.zeros(M), 0.0, None)
    assert out[lay.tracking][0] == pytest.approx(tracking, rel=1e-12)
    np.testing.assert_array_equal(out[lay.z], z)


@pytest.mark.parametrize('obstacles', [
    [(0.8, 0.3), (1.2, 1.5)],                     # in slot order, every obstacle constrained
    [(0.8, 0.3), (1.2, 1.5), (0.5, 1.6), (3.0, 3.0)],  # more obstacles than slots
])
def test_step_result_matches_the_general_expressions(obstacles):
    # The step's fast paths (slot order, back-end tracking cost) must report what the general
    # definitions give: cost of the returned plan, slack and activity from the residuals.
    from mecanum_nav.obstacles import ObstacleState
    from mecanum_nav.model import rollout
    from mecanum_nav.controller.backend import numeric_cost
    s = ControllerSettings(max_obstacles=3).validate()
    c = MpcController(s)
    obs = [ObstacleState(x, y, radius=0.08) for x, y in obstacles]
    x_ref = np.tile([2.0, 2.0, 0.0], (s.N + 1, 1))
    state = np.array([0.0, 0.0, 0.0])
    for _ in range(4):
        res = c.step(state, x_ref, obs)
        assert res.success
        X = rollout(state, res.U, s.Ts)
        np.testing.assert_allclose(res.X[:, :2], X[:, :2], atol=1e-12)
        r = res.dcbf_residual
        needed = np.max(np.where(np.isfinite(r), -r, 0.0), axis=0, initial=0.0)
        slack = np.where(needed > s.cbf_tolerance, needed, 0.0)
        np.testing.assert_array_equal(res.slack, slack)
        active = np.any(np.isfinite(r) & (r <= s.active_tolerance), axis=0) | (slack > 0)
        np.testing.assert_array_equal(res.active, active)
        assert res.cost == pytest.approx(numeric_cost(X, res.U, x_ref, s, slack), rel=1e-10)
        state = X[1]


@pytest.mark.parametrize('solver_max_iter, success', [(None, True), (1, False)])
def test_qpoases_status_without_stats_matches_the_solver_stats(solver_max_iter, success):
    # The production path reads qpOASES' stats only after a failure; its success flag and text
    # must be what the solver's stats say.
    from mecanum_nav.obstacles import ObstacleState
    c = MpcController(ControllerSettings(solver='qpoases', solver_max_iter=solver_max_iter))
    res = c.step([0.0, 0.0, 0.0], [2.0, 1.0, 0.0], [ObstacleState(0.6, 0.3, radius=0.05)])
    # after a failure the lane's solver is renewed: the failed one's stats are kept aside
    stats = c._backend._lane.buffer.stats() if success else c._backend.last_failure_stats
    assert res.success is success is stats['success']
    assert str(stats['return_status']) in res.status


def test_a_failed_qp_renews_the_solver_so_the_next_step_solves_again():
    """qpOASES refuses every hot start after a failed QP ("Unable to perform homotopy as previous
    QP is not solved"): a campaign worker reusing its controller then fell back to stopping for
    whole scenarios. The failed lane gets a fresh solver instance."""
    from mecanum_nav.obstacles import ObstacleState
    controller = MpcController(ControllerSettings())
    obstacles = [ObstacleState(x=1.0, y=1.0, radius=0.1)]
    assert controller.step([0.0, 1.0, 0.0], [2.0, 1.0, 0.0], obstacles).success
    backend = controller._backend
    solver_before = backend._lanes[0].solver
    real = backend._evaluate_iteration
    backend._evaluate_iteration = lambda u, w: (False, 'simulated qpOASES failure')
    failed = controller.step([0.0, 1.0, 0.0], [2.0, 1.0, 0.0], obstacles)
    backend._evaluate_iteration = real
    assert not failed.success and failed.fallback is not None
    assert backend._lanes[0].solver is not solver_before
    again = controller.step([0.02, 1.0, 0.0], [2.0, 1.0, 0.0], obstacles)
    assert again.success and again.fallback is None, again.status
