"""Production back-end: sequential convex programming, one (or a few) dense QPs per step.

Around a nominal input sequence U_bar (the shifted previous solution) the states are condensed,
X(U) ~ X_bar + S (U - U_bar), with X_bar the exact rollout of eq. 3 and S its Jacobian (closed form),
and every barrier is linearised at X_bar. The QP matrices come from one CasADi SX Function of the
parameter vector (built once, closed-form O(N^2) condensing) and go, inside one CasADi MX Function
per SCP iteration (build_scp_iteration), into one conic solver built once (daqp or qpOASES),
followed by an SX post-processing Function (exact rollout, nonlinear D-CBF residuals, cost): one
call from Python per QP. A numpy version of the QP matrices (qp_matrices) is kept as the readable
reference for the tests.
After each solve the nonlinear D-CBF inequality is checked on the exact rollout of the returned
inputs; while it is violated beyond cbf_tolerance (or the inputs moved more than
scp_step_tolerance from the linearisation point) the QP is re-linearised at the new solution, up to
max_iterations solves. The first D-CBF step (k = 0) is never optimistic: x_1 is linear in u_0 and
h is convex, so the linearised constraint implies the nonlinear one there.

Variables z = [U (3N, row-major per step) | slack of k = 0 (M) | slack of k >= 1 (M) |
arena slack (1) | w (K M, 'decay' only)].
Rows: D-CBF for k < K and slot j (index k M + j), then the arena, 4 per step k = 1..N.
"""
import contextlib
import ctypes
import os
import sys
import time

import casadi as ca
import numpy as np

from mecanum_nav.model import rollout
from mecanum_nav.controller.backend import BackendBase, BackendSolution, relaxation_cost, tracking_cost


QPOASES_SUCCESS = 'Successful return.'  # qpOASES' message for SUCCESSFUL_RETURN
DAQP_EXIT_FLAGS = {1: 'optimal', 2: 'soft optimal', -1: 'infeasible', -2: 'cycling',
                   -3: 'unbounded', -4: 'iteration limit', -5: 'nonconvex',
                   -6: 'overdetermined initial active set'}


def _conic_options(name, settings):
    opts = {'error_on_fail': False}
    limit = settings.solver_max_iter
    if name == 'qpoases':
        # qpOASES' MPC preset (Options::setToMPC) where CasADi exposes it: ~10 % faster here.
        # The Hessian is positive definite by construction (R > 0 plus the proximal floor, slack
        # weights > 0), so qpOASES' regularisation and iterative refinement are switched off
        # (another ~5 %; the solutions agree with them to 1e-7).
        opts.update({'printLevel': 'none', 'sparse': False, 'hessian_type': 'posdef',
                     'enableRamping': False, 'enableFarBounds': True, 'enableFlippingBounds': False,
                     'enableRegularisation': False, 'numRefinementSteps': 0,
                     'enableNZCTests': False, 'enableDriftCorrection': 0})
        if limit is not None:
            opts['nWSR'] = int(limit)
    elif name == 'daqp':
        if limit is not None:
            opts['daqp'] = {'iter_limit': int(limit)}
    elif name == 'osqp':
        opts.update({'osqp': {'verbose': False, 'eps_abs': 1e-6, 'eps_rel': 1e-6, 'polish': True,
                              'max_iter': int(limit) if limit is not None else 20000},
                     'warm_start_primal': True, 'warm_start_dual': True})
    elif name == 'proxqp':
        prox = {'eps_abs': 1e-9}
        if limit is not None:
            prox['max_iter'] = int(limit)
        opts.update({'proxqp': prox, 'warm_start_primal': True, 'warm_start_dual': True})
    return opts


def condensed_jacobian(x0, U_bar, Ts):
    """X_bar (N+1, 3), the exact rollout of U_bar from x0, and S = dX/dU (N+1, 3, N, 3)."""
    U_bar = np.asarray(U_bar, dtype=float).reshape(-1, 3)
    N = U_bar.shape[0]
    X_bar = rollout(x0, U_bar, Ts)
    theta = X_bar[:N, 2]
    c, s = np.cos(theta), np.sin(theta)
    S = np.zeros((N + 1, 3, N, 3))
    later = np.tril(np.ones((N + 1, N)), -1).astype(bool)  # later[i, m]: m < i
    # Position of step i w.r.t. the linear inputs of step m < i: Ts R2(theta_m).
    S[:, 0, :, 0] = np.where(later, Ts * c[None, :], 0.0)
    S[:, 0, :, 1] = np.where(later, -Ts * s[None, :], 0.0)
    S[:, 1, :, 0] = np.where(later, Ts * s[None, :], 0.0)
    S[:, 1, :, 1] = np.where(later, Ts * c[None, :], 0.0)
    # omega_l turns every later heading by Ts, which rotates the later displacements.
    dxy = np.column_stack([-s * U_bar[:, 0] - c * U_bar[:, 1], c * U_bar[:, 0] - s * U_bar[:, 1]])
    cum = np.vstack([np.zeros((1, 2)), np.cumsum(Ts * Ts * dxy, axis=0)])  # (N+1, 2)
    for d in range(2):
        S[:, d, :, 2] = np.where(later, cum[:, d][:, None] - cum[1:, d][None, :], 0.0)
    S[:, 2, :, 2] = np.where(later, Ts, 0.0)
    return X_bar, S


def _sx_matrix(n_rows, n_cols, entries):
    """Sparse SX matrix from a dict (row, col) -> expression (column-major nonzero order)."""
    keys = sorted(entries, key=lambda rc: (rc[1], rc[0]))
    sparsity = ca.Sparsity.triplet(n_rows, n_cols, [r for r, _ in keys], [c for _, c in keys])
    return ca.SX(sparsity, ca.vertcat(*[ca.SX(entries[k]) for k in keys]))


_DATA_FUNCTIONS = {}


def qp_data_function(N, K, M, Ts, decay_mode, layout):
    """build_qp_data_function, memoised per problem shape: building the expression graph takes
    ~1 s in Python, and a process (a test session, a parameter change back and forth) often needs
    the same shape again. The Function itself is immutable, so sharing it is safe."""
    key = (int(N), int(K), int(M), float(Ts), bool(decay_mode))
    if key not in _DATA_FUNCTIONS:
        _DATA_FUNCTIONS[key] = build_qp_data_function(N, K, M, Ts, decay_mode, layout)
    return _DATA_FUNCTIONS[key]


def build_qp_data_function(N, K, M, Ts, decay_mode, layout):
    """CasADi SX Function (p, u_bar, w_bar) -> (H, g, A, lba) of the condensed SCP-QP in the
    variables z = [U - U_bar | slacks | w], written with the closed-form O(N^2) condensing (suffix
    sums) instead of generic AD, so that one call evaluates in ~0.1 ms and the matrices stay CasADi
    DMs on their way to the conic solver."""
    p = ca.SX.sym('p', layout.size)
    u_bar = ca.SX.sym('u_bar', 3 * N)
    w_bar = ca.SX.sym('w_bar', K * M if decay_mode else 0)
    parts = layout.split(p)
    n_u = 3 * N
    n_z = n_u + 2 * M + 1 + (K * M if decay_mode else 0)
    n_rows = K * M + 4 * N
    x0, x_ref = parts['x0'], parts['x_ref']
    Q, R, Qf = parts['Q'], parts['R'], parts['Q_terminal']
    v1 = [u_bar[3 * m] for m in range(N)]
    v2 = [u_bar[3 * m + 1] for m in range(N)]
    om = [u_bar[3 * m + 2] for m in range(N)]
    # Nominal rollout.
    theta = [x0[2]]
    px, py = [x0[0]], [x0[1]]
    cs, sn = [], []
    for m in range(N):
        c, s = ca.cos(theta[m]), ca.sin(theta[m])
        cs.append(c)
        sn.append(s)
        px.append(px[m] + Ts * (c * v1[m] - s * v2[m]))
        py.append(py[m] + Ts * (s * v1[m] + c * v2[m]))
        theta.append(theta[m] + Ts * om[m])
    # B_m = Ts R2(theta_m): dp/dv_m; C_i: dp_i/domega_l = C_i - C_{l+1} for l <= i - 2.
    B = [[[Ts * cs[m], -Ts * sn[m]], [Ts * sn[m], Ts * cs[m]]] for m in range(N)]
    C = [[0, 0]]
    for m in range(N):
        C.append([C[m][0] + Ts * Ts * (-sn[m] * v1[m] - cs[m] * v2[m]),
                  C[m][1] + Ts * Ts * (cs[m] * v1[m] - sn[m] * v2[m])])
    Qp = [[Q[0], Q[1]] if i < N else [Qf[0], Qf[1]] for i in range(N + 1)]
    Qt = [Q[2] if i < N else Qf[2] for i in range(N + 1)]
    e = [[px[i] - x_ref[i, 0], py[i] - x_ref[i, 1]] for i in range(N + 1)]
    et = [theta[i] - x_ref[i, 2] for i in range(N + 1)]
    # Suffix sums over i >= j (index N + 1 = empty sum).
    zero2 = [0, 0]
    Qs, QCs, Qes = [zero2] * (N + 2), [zero2] * (N + 2), [zero2] * (N + 2)
    CQCs, CQes, Qts, Qtes = [0] * (N + 2), [0] * (N + 2), [0] * (N + 2), [0] * (N + 2)
    for i in range(N, -1, -1):
        Qs[i] = [Qs[i + 1][d] + Qp[i][d] for d in range(2)]
        QCs[i] = [QCs[i + 1][d] + Qp[i][d] * C[i][d] for d in range(2)]
        Qes[i] = [Qes[i + 1][d] + Qp[i][d] * e[i][d] for d in range(2)]
        CQCs[i] = CQCs[i + 1] + sum(C[i][d] * Qp[i][d] * C[i][d] for d in range(2))
        CQes[i] = CQes[i + 1] + sum(C[i][d] * Qp[i][d] * e[i][d] for d in range(2))
        Qts[i] = Qts[i + 1] + Qt[i]
        Qtes[i] = Qtes[i + 1] + Qt[i] * et[i]

    H = {}  # (row, col) -> expression; assembled once at the end (SX element insertion is slow)
    g_delta = [0] * n_u
    for m in range(N):
        for l in range(N):
            j = max(m, l) + 1
            if l <= m:  # symmetric block pair: compute once
                for a in range(2):
                    for b in range(2):
                        entry = sum(B[m][d][a] * Qs[j][d] * B[l][d][b] for d in range(2))
                        H[(3 * m + a, 3 * l + b)] = entry
                        H[(3 * l + b, 3 * m + a)] = entry
            j = max(m, l + 1) + 1
            if j <= N:
                vec = [QCs[j][d] - Qs[j][d] * C[l + 1][d] for d in range(2)]
                for a in range(2):
                    entry = sum(B[m][d][a] * vec[d] for d in range(2))
                    H[(3 * m + a, 3 * l + 2)] = entry
                    H[(3 * l + 2, 3 * m + a)] = entry
            if l > m:
                continue
            jw = max(m, l) + 2
            entry = Ts * Ts * Qts[max(m, l) + 1]
            if jw <= N:
                cl, cm = C[l + 1], C[m + 1]
                entry += (CQCs[jw] - sum(cm[d] * QCs[jw][d] for d in range(2))
                          - sum(QCs[jw][d] * cl[d] for d in range(2))
                          + sum(cm[d] * Qs[jw][d] * cl[d] for d in range(2)))
            H[(3 * m + 2, 3 * l + 2)] = entry
            H[(3 * l + 2, 3 * m + 2)] = entry
        for a in range(2):
            g_delta[3 * m + a] = sum(B[m][d][a] * Qes[m + 1][d] for d in range(2))
        gw = Ts * Qtes[m + 1]
        if m + 2 <= N:
            gw += CQes[m + 2] - sum(C[m + 1][d] * Qes[m + 2][d] for d in range(2))
        g_delta[3 * m + 2] = gw
    # Input weights, then the Levenberg-Marquardt proximal term (relative to the diagonal).
    rho_rel, rho_abs = parts['proximal'][0], parts['proximal'][1]
    for i in range(n_u):
        r_i = R[i % 3]
        H[(i, i)] = H[i, i] + r_i
        g_delta[i] = g_delta[i] + r_i * u_bar[i]
        H[(i, i)] = H[i, i] + 2 * (rho_rel * H[i, i] + rho_abs)
    g = [0] * n_z
    for i in range(n_u):
        g[i] = g_delta[i]
    for j in range(2 * M):
        H[(n_u + j, n_u + j)] = 2 * parts['slack_weight']
        g[n_u + j] = parts['slack_linear_weight']
    H[(n_u + 2 * M, n_u + 2 * M)] = 2 * parts['arena_slack_weight']
    g[n_u + 2 * M] = parts['arena_slack_weight']
    if decay_mode:
        for i in range(K * M):
            H[(n_u + 2 * M + 1 + i, n_u + 2 * M + 1 + i)] = 2 * parts['P_w']
            g[n_u + 2 * M + 1 + i] = -2 * parts['P_w']

    def position_row(k, weights):
        """Coefficients (dict column -> expr) of weights . delta p_k over delta U."""
        coeff = {}
        for m in range(k):
            for a in range(2):
                coeff[3 * m + a] = sum(weights[d] * B[m][d][a] for d in range(2))
        for l in range(k - 1):
            coeff[3 * l + 2] = sum(weights[d] * (C[k][d] - C[l + 1][d]) for d in range(2))
        return coeff

    A = {}
    lba = [0] * n_rows
    one_minus_gamma = 1 - parts['gamma']
    inflation = parts['inflation']
    for j in range(M):
        ob = parts['obstacles'][j, :]
        enabled = ob[5]
        radius = inflation + ob[4]
        h_bar, grad = [], []  # barrier and its position gradient 2 (p_k - o_j(k)) at X_bar
        for k in range(K + 1):
            ox, oy = ob[0] + k * Ts * ob[2], ob[1] + k * Ts * ob[3]
            dx, dy = px[k] - ox, py[k] - oy
            h_bar.append(dx * dx + dy * dy - radius * radius)
            grad.append([2 * dx, 2 * dy])
        for k in range(K):
            row = k * M + j
            if decay_mode:
                wb = w_bar[k * M + j]
                factor = one_minus_gamma * wb
                A[(row, n_u + 2 * M + 1 + k * M + j)] = -enabled * one_minus_gamma * h_bar[k]
                const = h_bar[k + 1]
            else:
                factor = one_minus_gamma
                const = h_bar[k + 1] - one_minus_gamma * h_bar[k]
            # Row = enabled * (grad_{k+1} . dp_{k+1}/dU - factor * grad_k . dp_k/dU), written per
            # column with the common factors pulled out (position_row of both steps, combined):
            # inputs of step k reach only p_{k+1}; earlier ones reach both.
            g1 = [enabled * grad[k + 1][d] for d in range(2)]
            if k > 0:
                e = [enabled * (grad[k + 1][d] - factor * grad[k][d]) for d in range(2)]
                shift = enabled * (sum(grad[k + 1][d] * C[k + 1][d] for d in range(2))
                                   - factor * sum(grad[k][d] * C[k][d] for d in range(2)))
            for m in range(k + 1):
                w = g1 if m == k else e
                for a in range(2):
                    A[(row, 3 * m + a)] = w[0] * B[m][0][a] + w[1] * B[m][1][a]
            for l in range(k):
                if l == k - 1:
                    A[(row, 3 * l + 2)] = sum(g1[d] * (C[k + 1][d] - C[k][d]) for d in range(2))
                else:
                    A[(row, 3 * l + 2)] = shift - (e[0] * C[l + 1][0] + e[1] * C[l + 1][1])
            A[(row, n_u + (j if k == 0 else M + j))] = 1
            lba[row] = -enabled * const
    arena = parts['arena']
    for k in range(1, N + 1):
        for q, (sign, coord, bound) in enumerate(((1, 0, arena[0]), (-1, 0, arena[1]),
                                                  (1, 1, arena[2]), (-1, 1, arena[3]))):
            row = K * M + 4 * (k - 1) + q
            weights = [sign if coord == 0 else 0, sign if coord == 1 else 0]
            for col, val in position_row(k, weights).items():
                A[(row, col)] = val
            A[(row, n_u + 2 * M)] = 1
            lba[row] = sign * bound - sign * (px[k] if coord == 0 else py[k])
    return ca.Function('mpc_dcbf_qp_data', [p, u_bar, w_bar],
                       [_sx_matrix(n_z, n_z, H), ca.vertcat(*g), _sx_matrix(n_rows, n_z, A),
                        ca.vertcat(*lba)],
                       ['p', 'u_bar', 'w_bar'], ['h', 'g', 'a', 'lba'])


_POST_FUNCTIONS = {}


def post_function(N, K, M, Ts, decay_mode, layout):
    """post_function_build, memoised per problem shape like qp_data_function."""
    key = (int(N), int(K), int(M), float(Ts), bool(decay_mode))
    if key not in _POST_FUNCTIONS:
        _POST_FUNCTIONS[key] = build_post_function(N, K, M, Ts, decay_mode, layout)
    return _POST_FUNCTIONS[key]


def build_post_function(N, K, M, Ts, decay_mode, layout):
    """CasADi SX Function (p, u_bar, z, umax) -> one flat vector with everything the SCP loop needs
    from a QP solution z: the clipped inputs U, slacks, decay rates, the exact rollout X of eq. 3,
    the nonlinear D-CBF residuals r (+inf for switched-off slots) and barrier values h, the
    violation max(-r - slack), the largest input change, the true cost of the plan and its
    tracking part (the same quantities as model.rollout, barrier.barrier_along,
    solvers.slot_residuals and solvers.numeric_cost, which the tests compare against) and z itself
    (to detect a non-finite solution, which fmin/fmax would hide). Evaluating them inside the
    CasADi call saves the numpy work and conversions of a Python post-processing (~0.2 ms per QP)."""
    p = ca.SX.sym('p', layout.size)
    u_bar = ca.SX.sym('u_bar', 3 * N)
    n_w = K * M if decay_mode else 0
    n_u = 3 * N
    z = ca.SX.sym('z', n_u + 2 * M + 1 + n_w)
    umax = ca.SX.sym('umax', n_u)
    parts = layout.split(p)
    U = ca.fmin(ca.fmax(u_bar + z[:n_u], -umax), umax)
    slack = ca.fmax(ca.fmax(z[n_u:n_u + M], z[n_u + M:n_u + 2 * M]), 0)
    arena_slack = ca.fmax(z[n_u + 2 * M], 0)
    decay = ca.fmax(z[n_u + 2 * M + 1:], 0)
    x0 = parts['x0']
    X = [x0]
    for k in range(N):
        x = X[-1]
        c, s = ca.cos(x[2]), ca.sin(x[2])
        u = U[3 * k:3 * k + 3]
        X.append(ca.vertcat(x[0] + Ts * (c * u[0] - s * u[1]), x[1] + Ts * (s * u[0] + c * u[1]),
                            x[2] + Ts * u[2]))
    one_minus_gamma = 1 - parts['gamma']
    h = [[None] * M for _ in range(N + 1)]
    r = [[None] * M for _ in range(K)]
    violation = ca.SX(0)
    true_slack = []
    for j in range(M):
        ob = parts['obstacles'][j, :]
        radius = parts['inflation'] + ob[4]
        for k in range(N + 1):
            dx = X[k][0] - (ob[0] + k * Ts * ob[2])
            dy = X[k][1] - (ob[1] + k * Ts * ob[3])
            h[k][j] = dx * dx + dy * dy - radius * radius
        needed = ca.SX(0)
        for k in range(K):
            factor = one_minus_gamma * (decay[k * M + j] if decay_mode else 1)
            residual = h[k + 1][j] - factor * h[k][j]
            needed = ca.fmax(needed, ca.if_else(ob[5] > 0.5, -residual, 0))
            violation = ca.fmax(violation, ca.if_else(ob[5] > 0.5, -residual - slack[j], 0))
            r[k][j] = ca.if_else(ob[5] > 0.5, residual, ca.inf)
        true_slack.append(ca.fmax(slack[j], needed))
    true_slack = ca.vertcat(*true_slack) if M else ca.SX(0, 1)
    tracking = tracking_cost(X, [U[3 * k:3 * k + 3] for k in range(N)], parts, N)
    merit = tracking + relaxation_cost(true_slack, arena_slack, decay if decay_mode else None, parts)
    step = ca.mmax(ca.fabs(U - u_bar))
    flat = [U, slack, arena_slack, decay, ca.vertcat(*X),
            ca.vertcat(*[r[k][j] for k in range(K) for j in range(M)]),
            ca.vertcat(*[h[k][j] for k in range(N + 1) for j in range(M)]), violation, step, merit,
            tracking, z]
    return ca.Function('mpc_dcbf_qp_post', [p, u_bar, z, umax], [ca.vertcat(*flat)],
                       ['p', 'u_bar', 'z', 'umax'], ['out'])


class PostLayout(object):
    """Slices of the flat output vector of build_post_function."""

    def __init__(self, N, K, M, n_w):
        sizes = [('U', 3 * N), ('slack', M), ('arena_slack', 1), ('decay', n_w),
                 ('X', 3 * (N + 1)), ('r', K * M), ('h', (N + 1) * M), ('violation', 1),
                 ('step', 1), ('merit', 1), ('tracking', 1), ('z', 3 * N + 2 * M + 1 + n_w)]
        offset = 0
        for name, size in sizes:
            setattr(self, name, slice(offset, offset + size))
            offset += size
        self.size = offset


def build_scp_iteration(data, post, conic, n_u, n_z, n_w, N):
    """One MX Function of one flat input [p | u_bar | w_bar | bounds] to the flat output of the
    post Function: QP data, trust-region bounds, the conic solve and the post-processing in one
    call, bounds = (v_max, omega_max, trust_region_v, trust_region_omega). QpBackend evaluates it
    through Function.buffer() on preallocated numpy arrays: no numpy <-> CasADi conversion at all
    (a normal call converts every argument and result, ~10 us each); the conic's stats stay
    readable through the buffer."""
    n_p = data.size1_in(0)
    inp = ca.MX.sym('in', n_p + n_u + n_w + 4)
    p, u_bar, w_bar, bounds = ca.vertsplit(inp, [0, n_p, n_p + n_u, n_p + n_u + n_w,
                                                 n_p + n_u + n_w + 4])
    umax = ca.repmat(ca.vertcat(bounds[0], bounds[0], bounds[1]), N, 1)
    # The linearisation point: the guess clipped to the input bounds, decay rates to w >= 0.
    u_bar = ca.fmin(ca.fmax(u_bar, -umax), umax)
    w_bar = ca.fmax(w_bar, 0)
    H, g, A, lba = data(p, u_bar, w_bar)
    radius = ca.repmat(ca.vertcat(bounds[2], bounds[2], bounds[3]), N, 1)
    n_rest = n_z - n_u
    lbz = ca.vertcat(ca.fmax(-umax, u_bar - radius) - u_bar, ca.DM.zeros(n_rest))
    ubz = ca.vertcat(ca.fmin(umax, u_bar + radius) - u_bar, ca.DM.inf(n_rest))
    z_guess = ca.vertcat(ca.DM.zeros(n_z - n_w), w_bar)
    sol = conic(h=H, g=g, a=A, lba=lba, uba=ca.DM.inf(lba.shape[0]), lbx=lbz, ubx=ubz,
                x0=z_guess)
    out = post(p, u_bar, sol['x'], umax)
    return ca.Function('mpc_dcbf_scp_iteration', [inp], [out], ['in'], ['out'],
                       {'error_on_fail': False})


def _flush_c_stdio():
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def _c_stdout_silenced():
    """Sends what C code writes to file descriptor 1 to /dev/null for the duration. qpOASES
    prints its licence banner whenever a solver instance is created (its printLevel option does
    not cover it): without this, at every controller build into node logs and terminals."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):   # no usable fd 1 (e.g. a closed stdout)
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        _flush_c_stdio()
        os.dup2(devnull, 1)
        yield
    finally:
        _flush_c_stdio()   # C's buffered output must reach /dev/null, not the restored fd 1
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class QpBackend(BackendBase):
    """Condensed SCP-QP of the MPC-DCBF problem for fixed N, Ts, slots and relaxation."""

    def __init__(self, settings, num_slots):
        BackendBase.__init__(self, settings, num_slots)
        N, M, K = self.N, self.M, self.K
        self.n_u = 3 * N
        self.n_w = K * M if self.decay else 0
        self.n_z = self.n_u + 2 * M + 1 + self.n_w
        self.n_rows = K * M + 4 * N
        self._data = qp_data_function(N, K, M, self.Ts, self.decay, self.layout)
        with _c_stdout_silenced():   # qpOASES' banner (see _c_stdout_silenced)
            self._solver = ca.conic('mpc_dcbf_qp', self.name,
                                    {'h': self._data.sparsity_out('h'),
                                     'a': self._data.sparsity_out('a')},
                                    _conic_options(self.name, settings))
        self._post_layout = PostLayout(N, K, M, self.n_w)
        self._iteration = build_scp_iteration(
            self._data, post_function(N, K, M, self.Ts, self.decay, self.layout), self._solver,
            self.n_u, self.n_z, self.n_w, N)
        n_p = self.layout.size
        self._in = np.zeros(n_p + self.n_u + self.n_w + 4)
        self._in_u = self._in[n_p:n_p + self.n_u]
        self._in_w = self._in[n_p + self.n_u:n_p + self.n_u + self.n_w]
        self._out = np.zeros(self._post_layout.size)
        # The buffer keeps raw pointers into these two arrays: they are written in place only,
        # never rebound, and live as long as the buffer (both are attributes of this object).
        with _c_stdout_silenced():   # the solver memory is created here: banner again
            self._buffer, self._evaluate = self._iteration.buffer()
        self._first_evaluation = True  # and once more at the first evaluation
        self._buffer.set_arg(0, memoryview(self._in))
        self._buffer.set_res(0, memoryview(self._out))
        self._bounds_key = None
        # Arena rows: +x, -x, +y, -y per step; the sign pattern and slack column never change.
        self._arena_sign = np.tile([1.0, -1.0, 1.0, -1.0], N)
        self._arena_coord = np.tile([0, 0, 1, 1], N)
        self._arena_step = np.repeat(np.arange(1, N + 1), 4)
        self.reset()

    def _bounds(self, settings):
        """Input bounds and trust region (v_max, omega_max, trust_region_v, trust_region_omega)
        into the iteration's input vector when they changed."""
        key = (settings.v_max, settings.omega_max, settings.scp_trust_region_v,
               settings.scp_trust_region_omega)
        if key != self._bounds_key:
            self._in[-4:] = key
            self._bounds_key = key

    def reset(self):
        self._warm = False

    def qp_matrices(self, x0, obstacle_rows, gamma_eff, settings, U_bar, w_bar):
        """Dense H, g, A, lba of the QP linearised around U_bar (and w_bar for 'decay'), in
        plain numpy: the readable reference the CasADi data Function is tested against (numpy to
        CasADi conversion of these dense matrices would cost more than the solve itself)."""
        N, M, K, Ts, n_u = self.N, self.M, self.K, self.Ts, self.n_u
        X_bar, S4 = condensed_jacobian(x0, U_bar.reshape(N, 3), Ts)
        S = S4.reshape(3 * (N + 1), n_u)
        u_bar = U_bar.reshape(-1)
        H = np.zeros((self.n_z, self.n_z))
        g = np.zeros(self.n_z)
        # Tracking: e = X_lin - x_ref = c + S U with c = X_bar - x_ref - S U_bar.
        weights = np.concatenate([np.tile(settings.Q, N), settings.Q_terminal])
        x_ref = self._x_ref
        c = (X_bar - x_ref).reshape(-1) - S @ u_bar
        WS = S * weights[:, None]
        H[:n_u, :n_u] = S.T @ WS
        # Levenberg-Marquardt style proximal term sum_i rho_i (U_i - U_bar_i)^2 with rho_i a
        # fraction of the Hessian diagonal: keeps each iterate where the linearisation is good
        # (a trust region, scale-free) and vanishes at the SCP fixed point.
        diag = np.arange(n_u)
        H[diag, diag] += np.tile(settings.R, N)
        rho = settings.scp_proximal_weight * H[diag, diag] + settings.scp_proximal_floor
        H[diag, diag] += 2.0 * rho
        g[:n_u] = WS.T @ c - 2.0 * rho * u_bar
        idx = np.arange(n_u, n_u + 2 * M)
        H[idx, idx] = 2.0 * settings.slack_weight
        g[idx] = settings.slack_linear_weight
        H[n_u + 2 * M, n_u + 2 * M] = 2.0 * settings.arena_slack_weight
        g[n_u + 2 * M] = settings.arena_slack_weight
        if self.decay:
            idx = np.arange(n_u + 2 * M + 1, self.n_z)
            H[idx, idx] = 2.0 * settings.P_w
            g[idx] = -2.0 * settings.P_w

        A = np.zeros((self.n_rows, self.n_z))
        lba = np.zeros(self.n_rows)
        if M:
            rows = obstacle_rows
            k = np.arange(K + 1, dtype=float)[:, None]
            ox = rows[None, :, 0] + k * Ts * rows[None, :, 2]          # (K+1, M)
            oy = rows[None, :, 1] + k * Ts * rows[None, :, 3]
            dx = X_bar[:K + 1, 0:1] - ox
            dy = X_bar[:K + 1, 1:2] - oy
            radius = settings.robot_radius + settings.d_safe + rows[None, :, 4]
            h_bar = dx * dx + dy * dy - radius * radius                  # (K+1, M)
            S_pos = S4[:K + 1, 0:2].reshape(K + 1, 2, n_u)
            a = 2.0 * (dx[:, :, None] * S_pos[:, None, 0, :] + dy[:, :, None] * S_pos[:, None, 1, :])
            b = h_bar - a @ u_bar                                          # hlin_k = a_k U + b_k
            enabled = rows[None, :, 5]
            one_minus_gamma = 1.0 - gamma_eff
            if self.decay:
                wb = w_bar.reshape(K, M)
                coef = a[1:] - (one_minus_gamma * wb)[:, :, None] * a[:-1]
                const = b[1:] - one_minus_gamma * wb * b[:-1] + one_minus_gamma * wb * h_bar[:-1]
                wcol = n_u + 2 * M + 1 + np.arange(K * M)
                A[np.arange(K * M), wcol] = -(one_minus_gamma * h_bar[:-1] * enabled).reshape(-1)
            else:
                coef = a[1:] - one_minus_gamma * a[:-1]
                const = b[1:] - one_minus_gamma * b[:-1]
            A[:K * M, :n_u] = (coef * enabled[:, :, None]).reshape(K * M, n_u)
            # k = 0 has its own slack: a slack needed later in the horizon must not relax the
            # step that is applied.
            slack_col = n_u + np.tile(np.arange(M), K) + np.repeat(np.where(np.arange(K) == 0, 0, M), M)
            A[np.arange(K * M), slack_col] = 1.0
            lba[:K * M] = -(const * enabled).reshape(-1)
        # Arena: sign * x_lin + arena_slack >= sign * bound.
        arena = settings.arena
        bound = np.array([arena[0], -arena[1], arena[2], -arena[3]])
        rows_a = K * M + np.arange(4 * N)
        lin_rows = 3 * self._arena_step + self._arena_coord
        S_rows = S[lin_rows]
        x_lin0 = X_bar.reshape(-1)[lin_rows] - S_rows @ u_bar
        A[rows_a, :n_u] = self._arena_sign[:, None] * S_rows
        A[rows_a, n_u + 2 * M] = 1.0
        lba[rows_a] = np.tile(bound, N) - self._arena_sign * x_lin0
        return H, g, A, lba

    def solve(self, p, x0, obstacle_rows, gamma_eff, settings, U_guess, w_guess):
        N, M, K = self.N, self.M, self.K
        self._bounds(settings)
        self._in[:self.layout.size] = p
        out_layout = self._post_layout
        u_bar = np.asarray(U_guess, dtype=float).reshape(-1)  # clipped inside the iteration
        w_bar = np.asarray(w_guess, dtype=float).reshape(-1) if self.decay else None
        status, solver_time, candidates = 'not solved', 0.0, []
        # Without a warm start (after reset) the linearisation point is the controller's heuristic
        # guess; one more iteration there is cheap insurance (the first QPs are the slowest:
        # qpOASES starts from an empty active set).
        cold = not self._warm
        self._warm = True
        max_iterations = max(settings.max_iterations, 2) if cold else settings.max_iterations
        # A plan that violates the nonlinear D-CBF gets up to as many extra iterations again.
        for iterations in range(1, 2 * max_iterations + 1):
            t0 = time.perf_counter()
            # QP data, trust region around the linearisation point (the kinematics are far from
            # linear in the heading, so a Gauss-Newton step in omega alone would swing
            # bang-bang), the QP and the exact rollout / nonlinear D-CBF check of its inputs.
            self._in_u[:] = u_bar
            if self.decay:
                self._in_w[:] = w_bar
            if self._first_evaluation:
                with _c_stdout_silenced():
                    self._evaluate()
                self._first_evaluation = False
            else:
                self._evaluate()
            solver_time += time.perf_counter() - t0
            out = self._out.copy()  # the buffer is overwritten by the next iteration
            if self.name == 'qpoases' and self._buffer.ret() == 0:
                # CasADi's qpOASES interface returns non-zero exactly when qpOASES did not
                # return SUCCESSFUL_RETURN (tested); reading the stats dictionary after an
                # evaluation costs ~40 us, so it is read only when something went wrong.
                success, status = True, QPOASES_SUCCESS
            else:
                stats = self._buffer.stats()
                success = stats.get('success', False)
                status = stats.get('return_status', 'unknown')
                if self.name == 'daqp':
                    status = DAQP_EXIT_FLAGS.get(status, status)
                status = str(status)
            if not success or not np.all(np.isfinite(out[out_layout.z])):
                self.reset()
                return BackendSolution(None, None, None, 0.0, False,
                                       'QP %s: %s' % (self.name, status), iterations, solver_time)
            U = out[out_layout.U].reshape(N, 3)
            slack = out[out_layout.slack]
            arena_slack = float(out[out_layout.arena_slack][0])
            decay = out[out_layout.decay].reshape(K, M) if self.decay else None
            X = out[out_layout.X].reshape(N + 1, 3)
            r = out[out_layout.r].reshape(K, M)
            h = out[out_layout.h].reshape(N + 1, M)
            violation, step, merit, tracking = out[out_layout.violation.start:
                                                   out_layout.tracking.stop]
            feasible = violation <= settings.cbf_tolerance
            candidates.append((feasible, violation, merit, U, slack, decay, arena_slack, X, r, h,
                               tracking))
            if feasible and (step <= settings.scp_step_tolerance or iterations >= max_iterations):
                break
            u_bar = out[out_layout.U]
            if self.decay:
                w_bar = out[out_layout.decay]
        best = candidates[-1]
        if len(candidates) > 1:
            # Keep the iterate that satisfies the nonlinear D-CBF (up to its slack) at the lowest
            # true cost; if none does, the one with the smallest violation.
            best = min(candidates, key=lambda cand: (0.0 if cand[0] else cand[1], cand[2]))
        _, _, _, U, slack, decay, arena_slack, X, r, h, tracking = best
        solution = BackendSolution(U, slack, decay, arena_slack, True, status, iterations,
                                   solver_time)
        solution.X, solution.residual, solution.barrier = X, r, h
        solution.tracking_cost = float(tracking)
        return solution
