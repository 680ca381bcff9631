"""Production back-end: sequential convex programming, one (or a few) dense QPs per step.

Around a nominal input sequence U_bar (the shifted previous solution) the states are condensed,
X(U) ~ X_bar + S (U - U_bar) with X_bar the exact rollout of eq. 3 and S its Jacobian, and every
barrier is linearised at X_bar. The QP's matrices come from one CasADi SX Function of the
parameter vector (built once); the QP is solved by a CasADi conic plug-in (daqp, qpOASES, OSQP,
proxqp). After each solve the nonlinear D-CBF inequality is checked on the exact rollout of the
returned inputs; if it is violated beyond the tolerance (or the inputs moved far from the
linearisation point) the QP is re-linearised at the new solution, up to max_iterations times.
The first D-CBF step (k = 0) is exact up to convexity: x_1 is linear in u_0 and h is convex, so
the linearised constraint implies the nonlinear one there.
"""
import time

import casadi as ca
import numpy as np

from .model import rollout
from .solvers import (BackendSolution, ParameterLayout, relaxation_cost, slot_residuals,
                      symbolic_barrier, symbolic_step, tracking_cost)


def _conic_options(name, settings):
    opts = {'error_on_fail': False}
    limit = settings.solver_max_iter
    if name == 'qpoases':
        opts.update({'printLevel': 'none', 'sparse': False, 'hessian_type': 'posdef',
                     'error_on_fail': False})
        if limit is not None:
            opts['nWSR'] = int(limit)
    elif name == 'daqp':
        daqp = {}
        if limit is not None:
            daqp['iter_limit'] = int(limit)
        if daqp:
            opts['daqp'] = daqp
    elif name == 'osqp':
        osqp = {'verbose': False, 'eps_abs': 1e-7, 'eps_rel': 1e-7, 'polish': True,
                'max_iter': int(limit) if limit is not None else 20000}
        opts.update({'osqp': osqp, 'warm_start_primal': True, 'warm_start_dual': True})
    elif name == 'proxqp':
        prox = {'eps_abs': 1e-8}
        if limit is not None:
            prox['max_iter'] = int(limit)
        opts.update({'proxqp': prox, 'warm_start_primal': True, 'warm_start_dual': True})
    return opts


class QpBackend(object):
    """Condensed SCP-QP of the MPC-DCBF problem for fixed N, Ts, slots and relaxation."""

    def __init__(self, settings, num_slots):
        self.name = settings.solver
        self.N, self.M = settings.N, int(num_slots)
        self.K = settings.N if settings.cbf_horizon is None else settings.cbf_horizon
        self.Ts = settings.Ts
        self.decay = settings.relaxation == 'decay'
        self.layout = ParameterLayout(self.N, self.M)
        self._build(settings)

    def _build(self, settings):
        N, M, K, Ts = self.N, self.M, self.K, self.Ts
        p = ca.SX.sym('p', self.layout.size)
        u_bar = ca.SX.sym('u_bar', 3 * N)
        w_bar = ca.SX.sym('w_bar', K * M if self.decay else 0)
        parts = self.layout.split(p)
        x0 = parts['x0']
        X_bar = [x0]
        for k in range(N):
            X_bar.append(symbolic_step(X_bar[-1], u_bar[3 * k:3 * k + 3], Ts))
        X_bar_vec = ca.vertcat(*X_bar)
        S = ca.jacobian(X_bar_vec, u_bar)

        self.n_u = 3 * N
        self.n_z = 3 * N + M + 1 + (K * M if self.decay else 0)
        z = ca.SX.sym('z', self.n_z)
        U_vec = z[:3 * N]
        slack = z[3 * N:3 * N + M]
        arena_slack = z[3 * N + M]
        decay = z[3 * N + M + 1:] if self.decay else None
        dX = ca.mtimes(S, U_vec - u_bar)
        X_lin = [X_bar[k] + dX[3 * k:3 * k + 3] for k in range(N + 1)]
        U = [U_vec[3 * k:3 * k + 3] for k in range(N)]

        rows = []
        gamma = parts['gamma']
        inflation = parts['inflation']
        for j in range(M):
            obstacle = parts['obstacles'][j, :]
            enabled = obstacle[5]
            h_bar = [symbolic_barrier(X_bar[k][0], X_bar[k][1], obstacle, k, Ts, inflation)
                     for k in range(K + 1)]

            def h_lin(k):
                if k == 0:
                    return h_bar[0]  # x_0 is fixed: exact
                ox = obstacle[0] + k * Ts * obstacle[2]
                oy = obstacle[1] + k * Ts * obstacle[3]
                return (h_bar[k] + 2 * (X_bar[k][0] - ox) * dX[3 * k]
                        + 2 * (X_bar[k][1] - oy) * dX[3 * k + 1])

            for k in range(K):
                if self.decay:
                    w_b = w_bar[k * M + j]
                    rhs = (1 - gamma) * (w_b * h_lin(k) + (decay[k * M + j] - w_b) * h_bar[k])
                else:
                    rhs = (1 - gamma) * h_lin(k)
                rows.append(enabled * (h_lin(k + 1) - rhs) + slack[j])
        xmin, xmax, ymin, ymax = (parts['arena'][i] for i in range(4))
        for k in range(1, N + 1):
            rows += [X_lin[k][0] - xmin + arena_slack, xmax - X_lin[k][0] + arena_slack,
                     X_lin[k][1] - ymin + arena_slack, ymax - X_lin[k][1] + arena_slack]
        c = ca.vertcat(*rows)
        f = tracking_cost(X_lin, U, parts, N) + relaxation_cost(slack, arena_slack, decay, parts)
        H, grad = ca.hessian(f, z)
        zero = ca.DM.zeros(self.n_z)
        g0 = ca.substitute(grad, z, zero)
        A = ca.jacobian(c, z)
        lba = -ca.substitute(c, z, zero)
        self.n_rows = c.shape[0]
        self._data = ca.Function('mpc_dcbf_qp_data', [p, u_bar, w_bar], [H, g0, A, lba])
        self._solver = ca.conic('mpc_dcbf_qp', self.name, {'h': H.sparsity(), 'a': A.sparsity()},
                                _conic_options(self.name, settings))
        self._uba = ca.DM.inf(self.n_rows)
        self._bounds_key = None
        self._lam_x = np.zeros(self.n_z)
        self._lam_a = np.zeros(self.n_rows)

    def _bounds(self, settings):
        key = (settings.v_max, settings.omega_max)
        if key != self._bounds_key:
            lbz = np.zeros(self.n_z)
            ubz = np.full(self.n_z, np.inf)
            umax = np.tile([settings.v_max, settings.v_max, settings.omega_max], self.N)
            lbz[:self.n_u], ubz[:self.n_u] = -umax, umax
            self._lbz, self._ubz, self._bounds_key = ca.DM(lbz), ca.DM(ubz), key
        return self._lbz, self._ubz

    def reset(self):
        self._lam_x[:] = 0.0
        self._lam_a[:] = 0.0

    def solve(self, p, x0, obstacle_rows, gamma_eff, settings, U_guess, w_guess):
        N, M, K = self.N, self.M, self.K
        lbz, ubz = self._bounds(settings)
        u_bar = np.clip(np.asarray(U_guess, dtype=float).reshape(-1), np.asarray(lbz)[:self.n_u, 0],
                        np.asarray(ubz)[:self.n_u, 0])
        w_bar = (np.maximum(np.asarray(w_guess, dtype=float).reshape(-1), 0.0) if self.decay
                 else np.zeros(0))
        inflation = settings.robot_radius + settings.d_safe
        z_guess = np.zeros(self.n_z)
        status, iterations, solver_time = 'not solved', 0, 0.0
        best = None
        for iterations in range(1, settings.max_iterations + 1):
            z_guess[:self.n_u] = u_bar
            if self.decay:
                z_guess[self.n_u + M + 1:] = w_bar
            t0 = time.perf_counter()
            H, g, A, lba = self._data(p, u_bar, w_bar)
            sol = self._solver(h=H, g=g, a=A, lba=lba, uba=self._uba, lbx=lbz, ubx=ubz,
                               x0=z_guess, lam_x0=self._lam_x, lam_a0=self._lam_a)
            solver_time += time.perf_counter() - t0
            stats = self._solver.stats()
            status = str(stats.get('return_status', 'unknown'))
            z = np.asarray(sol['x']).reshape(-1)
            if not stats.get('success', False) or not np.all(np.isfinite(z)):
                return BackendSolution(None, None, None, 0.0, False, 'QP %s: %s' % (self.name, status),
                                       iterations, solver_time)
            self._lam_x = np.asarray(sol['lam_x']).reshape(-1)
            self._lam_a = np.asarray(sol['lam_a']).reshape(-1)
            U = z[:self.n_u].reshape(N, 3)
            slack = np.maximum(z[self.n_u:self.n_u + M], 0.0)
            arena_slack = max(float(z[self.n_u + M]), 0.0)
            decay = z[self.n_u + M + 1:].reshape(K, M) if self.decay else None
            best = (U, slack, decay, arena_slack)
            X = rollout(x0, U, self.Ts)
            r = slot_residuals(X, obstacle_rows, inflation, gamma_eff, self.Ts, K, decay)
            violation = float(np.max(-r - slack[None, :], initial=0.0)) if M else 0.0
            step = float(np.max(np.abs(U.reshape(-1) - u_bar)))
            if violation <= settings.cbf_tolerance and step <= settings.scp_step_tolerance:
                break
            u_bar = U.reshape(-1)
            if self.decay:
                w_bar = np.maximum(decay.reshape(-1), 0.0)
        U, slack, decay, arena_slack = best
        return BackendSolution(U, slack, decay, arena_slack, True, status, iterations, solver_time)
