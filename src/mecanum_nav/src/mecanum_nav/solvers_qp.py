"""Production back-end: sequential convex programming, one (or a few) dense QPs per step.

Around a nominal input sequence U_bar (the shifted previous solution) the states are condensed,
X(U) ~ X_bar + S (U - U_bar), with X_bar the exact rollout of eq. 3 and S its Jacobian (closed form,
vectorised numpy), and every barrier is linearised at X_bar. The QP (fixed dense sparsity) is one
CasADi conic built once (daqp, qpOASES, OSQP, proxqp); per step only its numeric matrices change.
After each solve the nonlinear D-CBF inequality is checked on the exact rollout of the returned
inputs; while it is violated beyond cbf_tolerance (or the inputs moved more than
scp_step_tolerance from the linearisation point) the QP is re-linearised at the new solution, up to
max_iterations solves. The first D-CBF step (k = 0) is never optimistic: x_1 is linear in u_0 and
h is convex, so the linearised constraint implies the nonlinear one there.

Variables z = [U (3N, row-major per step) | slack of k = 0 (M) | slack of k >= 1 (M) |
arena slack (1) | w (K M, 'decay' only)].
Rows: D-CBF for k < K and slot j (index k M + j), then the arena, 4 per step k = 1..N.
"""
import time

import casadi as ca
import numpy as np

from .model import rollout
from .solvers import BackendSolution, ParameterLayout, numeric_cost, slot_residuals


DAQP_EXIT_FLAGS = {1: 'optimal', 2: 'soft optimal', -1: 'infeasible', -2: 'cycling',
                   -3: 'unbounded', -4: 'iteration limit', -5: 'nonconvex',
                   -6: 'overdetermined initial active set'}


def _conic_options(name, settings):
    opts = {'error_on_fail': False}
    limit = settings.solver_max_iter
    if name == 'qpoases':
        opts.update({'printLevel': 'none', 'sparse': False, 'hessian_type': 'posdef'})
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


class QpBackend(object):
    """Condensed SCP-QP of the MPC-DCBF problem for fixed N, Ts, slots and relaxation."""

    def __init__(self, settings, num_slots):
        self.name = settings.solver
        self.N, self.M = settings.N, int(num_slots)
        self.K = settings.N if settings.cbf_horizon is None else settings.cbf_horizon
        self.Ts = settings.Ts
        self.decay = settings.relaxation == 'decay'
        self.layout = ParameterLayout(self.N, self.M)
        N, M, K = self.N, self.M, self.K
        self.n_u = 3 * N
        self.n_w = K * M if self.decay else 0
        self.n_z = self.n_u + 2 * M + 1 + self.n_w
        self.n_rows = K * M + 4 * N
        self._solver = ca.conic('mpc_dcbf_qp', self.name,
                                {'h': ca.Sparsity.dense(self.n_z, self.n_z),
                                 'a': ca.Sparsity.dense(self.n_rows, self.n_z)},
                                _conic_options(self.name, settings))
        self._uba = ca.DM.inf(self.n_rows)
        self._bounds_key = None
        # Arena rows: +x, -x, +y, -y per step; the sign pattern and slack column never change.
        self._arena_sign = np.tile([1.0, -1.0, 1.0, -1.0], N)
        self._arena_coord = np.tile([0, 0, 1, 1], N)
        self._arena_step = np.repeat(np.arange(1, N + 1), 4)
        self.reset()

    def _bounds(self, settings):
        key = (settings.v_max, settings.omega_max, settings.scp_trust_region_v,
               settings.scp_trust_region_omega)
        if key != self._bounds_key:
            self._trust_radius = np.tile([settings.scp_trust_region_v, settings.scp_trust_region_v,
                                          settings.scp_trust_region_omega], self.N)
            lbz = np.zeros(self.n_z)
            ubz = np.full(self.n_z, np.inf)
            umax = np.tile([settings.v_max, settings.v_max, settings.omega_max], self.N)
            lbz[:self.n_u], ubz[:self.n_u] = -umax, umax
            self._umax = umax
            self._lbz_np, self._ubz_np = lbz, ubz
            self._lbz, self._ubz, self._bounds_key = ca.DM(lbz), ca.DM(ubz), key
        return self._lbz, self._ubz

    def reset(self):
        self._lam_x = np.zeros(self.n_z)
        self._lam_a = np.zeros(self.n_rows)

    def qp_matrices(self, x0, obstacle_rows, gamma_eff, settings, U_bar, w_bar):
        """Dense H, g, A, lba of the QP linearised around U_bar (and w_bar for 'decay')."""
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
        lbz, ubz = self._bounds(settings)
        self._x_ref = p[self.layout.slices['x_ref']].reshape(N + 1, 3)
        u_bar = np.clip(np.asarray(U_guess, dtype=float).reshape(-1), -self._umax, self._umax)
        w_bar = (np.maximum(np.asarray(w_guess, dtype=float).reshape(-1), 0.0) if self.decay
                 else np.zeros(0))
        inflation = settings.robot_radius + settings.d_safe
        z_guess = np.zeros(self.n_z)
        status, solver_time, best = 'not solved', 0.0, None
        x_ref = self._x_ref
        # Without a warm start the linearisation point is far off: allow more iterations once.
        cold = not np.any(u_bar)
        max_iterations = max(settings.max_iterations, 10) if cold else settings.max_iterations
        # A plan that violates the nonlinear D-CBF gets up to as many extra iterations again.
        for iterations in range(1, 2 * max_iterations + 1):
            z_guess[:self.n_u] = u_bar
            if self.decay:
                z_guess[self.n_u + 2 * M + 1:] = w_bar
            t0 = time.perf_counter()
            H, g, A, lba = self.qp_matrices(x0, obstacle_rows, gamma_eff, settings, u_bar, w_bar)
            # Trust region around the linearisation point (the kinematics are far from linear in
            # the heading, so a Gauss-Newton step in omega alone would swing bang-bang).
            radius = self._trust_radius
            lb_u = np.maximum(-self._umax, u_bar - radius)
            ub_u = np.minimum(self._umax, u_bar + radius)
            lbz_np, ubz_np = self._lbz_np.copy(), self._ubz_np.copy()
            lbz_np[:self.n_u], ubz_np[:self.n_u] = lb_u, ub_u
            sol = self._solver(h=H, g=g, a=A, lba=lba, uba=self._uba, lbx=lbz_np, ubx=ubz_np,
                               x0=z_guess, lam_x0=self._lam_x, lam_a0=self._lam_a)
            solver_time += time.perf_counter() - t0
            stats = self._solver.stats()
            status = stats.get('return_status', 'unknown')
            if self.name == 'daqp':
                status = DAQP_EXIT_FLAGS.get(status, status)
            status = str(status)
            z = np.asarray(sol['x']).reshape(-1)
            if not stats.get('success', False) or not np.all(np.isfinite(z)):
                self.reset()
                return BackendSolution(None, None, None, 0.0, False, 'QP %s: %s' % (self.name, status),
                                       iterations, solver_time)
            self._lam_x = np.asarray(sol['lam_x']).reshape(-1)
            self._lam_a = np.asarray(sol['lam_a']).reshape(-1)
            U = np.clip(z[:self.n_u], -self._umax, self._umax).reshape(N, 3)
            slack = np.maximum(np.maximum(z[self.n_u:self.n_u + M], z[self.n_u + M:self.n_u + 2 * M]),
                               0.0)
            arena_slack = max(float(z[self.n_u + 2 * M]), 0.0)
            decay = np.maximum(z[self.n_u + 2 * M + 1:], 0.0).reshape(K, M) if self.decay else None
            X = rollout(x0, U, self.Ts)
            r = slot_residuals(X, obstacle_rows, inflation, gamma_eff, self.Ts, K, decay)
            violation = float(np.max(-r - slack[None, :], initial=0.0)) if M else 0.0
            step = float(np.max(np.abs(U.reshape(-1) - u_bar)))
            # Keep the iterate that satisfies the nonlinear D-CBF (up to its slack) at the lowest
            # true cost; if none does, the one with the smallest violation.
            feasible = violation <= settings.cbf_tolerance
            true_slack = np.maximum(slack, np.max(-r, axis=0, initial=0.0)) if M else slack
            merit = numeric_cost(X, U, x_ref, settings, true_slack, arena_slack, decay)
            key = (0.0 if feasible else violation, merit)
            if best is None or key < best[0]:
                best = (key, (U, slack, decay, arena_slack))
            if feasible and (step <= settings.scp_step_tolerance or iterations >= max_iterations):
                break
            u_bar = U.reshape(-1)
            if self.decay:
                w_bar = decay.reshape(-1)
        U, slack, decay, arena_slack = best[1]
        return BackendSolution(U, slack, decay, arena_slack, True, status, iterations, solver_time)
