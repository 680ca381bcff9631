"""Reference back-end: the full nonlinear MPC-DCBF problem (paper eq. 5-9 and 15) solved by IPOPT.

Multiple shooting: states and inputs are decision variables, eq. 3 is an equality constraint, the
D-CBF inequalities are the exact nonlinear ones. Built once with nlpsol; everything that may change
between steps is in the parameter vector or the variable bounds. Warm-started from the shifted
previous solution (primal and dual).
"""
import time

import casadi as ca
import numpy as np

from mecanum_nav.model import rollout
from mecanum_nav.controller.backend import (COL, BackendBase, BackendSolution, DecisionLayout,
                                            dcbf_expression,
                                            relaxation_cost, symbolic_barrier, symbolic_step,
                                            tracking_cost, wheel_rim_speeds)


class NlpBackend(BackendBase):
    """IPOPT on the exact nonlinear problem for fixed N, Ts, slots and relaxation."""

    def __init__(self, settings, num_slots):
        BackendBase.__init__(self, settings, num_slots)
        self._build(settings)

    def _build(self, settings):
        N, M, K, Ts = self.N, self.M, self.K, self.Ts
        p = ca.SX.sym('p', self.layout.size)
        parts = self.layout.split(p)
        z_layout = self.z_layout = DecisionLayout(N, K, M, self.decay, states=True)
        z = ca.SX.sym('z', z_layout.size)
        X = [z[z_layout.states.start + 3 * k:z_layout.states.start + 3 * k + 3]
             for k in range(N + 1)]
        U = [z[z_layout.input_index(k, 0):z_layout.input_index(k, 0) + 3] for k in range(N)]
        slack = z[z_layout.slacks]
        arena_slack = z[z_layout.arena_slack_index]
        decay = z[z_layout.decay] if self.decay else None

        equalities = [X[0] - parts['x0']]
        for k in range(N):
            equalities.append(X[k + 1] - symbolic_step(X[k], U[k], Ts))
        inequalities = []
        gamma, inflation = parts['gamma'], parts['inflation']
        for j in range(M):
            obstacle = parts['obstacles'][j, :]
            h = [symbolic_barrier(X[k][0], X[k][1], obstacle, k, Ts, inflation,
                                  parts['max_inflation']) for k in range(K + 1)]
            for k in range(K):
                w = z[z_layout.decay_index(k, j)] if self.decay else 1
                inequalities.append(obstacle[COL.ENABLED]
                                    * dcbf_expression(h[k + 1], h[k], gamma, w)
                                    + z[z_layout.slack_index(k, j)])
        xmin, xmax, ymin, ymax = (parts['arena'][i] for i in range(4))
        for k in range(1, N + 1):
            inequalities += [X[k][0] - xmin + arena_slack, xmax - X[k][0] + arena_slack,
                             X[k][1] - ymin + arena_slack, ymax - X[k][1] + arena_slack]
        n_inequalities = len(inequalities)
        # Wheel polytope: |W u_k| <= r w_max, two-sided rows whose bounds are set per solve.
        lever = parts['wheels'][1]
        wheels = []
        if settings.uses_wheel_polytope:
            for k in range(N):
                wheels += wheel_rim_speeds(U[k], lever)
        # Wheel-speed rate: |W (u_k - u_{k-1})| <= limit, u_{-1} the previous input (parameter);
        # the limit is a parameter too, so the rows are two-sided with bounds +-1 after scaling.
        rates = []
        if settings.uses_wheel_rate_limit:
            for k in range(N):
                before = parts['previous_input'] if k == 0 else U[k - 1]
                rates += [change / parts['wheel_rate'][0]
                          for change in wheel_rim_speeds(U[k] - before, lever)]
        g = ca.vertcat(*(equalities + inequalities + wheels + rates))
        self.n_eq = 3 * (N + 1)
        self.n_g = g.shape[0]
        self._wheel_rows = slice(self.n_eq + n_inequalities, self.n_eq + n_inequalities
                                 + len(wheels))
        self._rate_rows = slice(self._wheel_rows.stop, self.n_g)
        f = tracking_cost(X, U, parts, N) + relaxation_cost(slack, arena_slack, decay, parts)
        ipopt = {'print_level': 0, 'sb': 'yes', 'tol': 1e-8, 'constr_viol_tol': 1e-8,
                 'max_iter': int(settings.solver_max_iter) if settings.solver_max_iter else 500,
                 'warm_start_init_point': 'yes', 'warm_start_bound_push': 1e-9,
                 'warm_start_mult_bound_push': 1e-9, 'mu_strategy': 'adaptive'}
        if settings.solver_time_limit is not None:
            ipopt['max_wall_time'] = float(settings.solver_time_limit)
        self._solver = ca.nlpsol('mpc_dcbf_nlp', 'ipopt', {'x': z, 'p': p, 'f': f, 'g': g},
                                 {'ipopt': ipopt, 'print_time': False, 'error_on_fail': False})
        self._lbg = np.concatenate([np.zeros(self.n_eq), np.zeros(self.n_g - self.n_eq)])
        self._ubg = np.concatenate([np.zeros(self.n_eq), np.full(self.n_g - self.n_eq, np.inf)])
        self.reset()

    def reset(self):
        self._lam_x = np.zeros(self.z_layout.size)
        self._lam_g = np.zeros(self.n_g)

    def solve(self, p, settings, U_guess, w_guess, lane=0):
        """BackendBase.solve; IPOPT keeps no state per lane (warm start: U_guess and the
        multipliers of the last solve)."""
        N, M, K = self.N, self.M, self.K
        x0 = np.asarray(p[self.layout.slices['x0']], dtype=float)
        z_layout = self.z_layout
        inputs, states = z_layout.inputs, z_layout.states
        lbz = np.full(z_layout.size, -np.inf)
        ubz = np.full(z_layout.size, np.inf)
        umax = np.tile(settings.input_bounds, N)
        lbz[inputs], ubz[inputs] = -umax, umax
        lbz[z_layout.relaxations] = 0.0
        ubz[z_layout.decay] = 1.0  # w > 1 would relax the row where h(x_k) < 0
        self._lbg[self._wheel_rows] = -settings.rim_speed_limit
        self._ubg[self._wheel_rows] = settings.rim_speed_limit
        self._lbg[self._rate_rows] = -1.0
        self._ubg[self._rate_rows] = 1.0
        # A start inside the input set and the rate limit from the previous input (as qp.py).
        previous = p[self.layout.slices['previous_input']]
        U_guess, previous = settings.feasible_guess(U_guess, previous)
        if settings.uses_wheel_rate_limit:
            p = np.array(p, dtype=float)
            p[self.layout.slices['previous_input']] = previous
        z0 = np.zeros(z_layout.size)
        z0[states] = rollout(x0, U_guess, self.Ts).reshape(-1)
        z0[inputs] = U_guess.reshape(-1)
        if self.decay:
            z0[z_layout.decay] = np.clip(np.asarray(w_guess).reshape(-1), 0.0, 1.0)
        t0 = time.perf_counter()
        sol = self._solver(x0=z0, p=p, lbx=lbz, ubx=ubz, lbg=self._lbg, ubg=self._ubg,
                           lam_x0=self._lam_x, lam_g0=self._lam_g)
        solver_time = time.perf_counter() - t0
        stats = self._solver.stats()
        status = str(stats.get('return_status', 'unknown'))
        iterations = int(stats.get('iter_count', 0))
        z = np.asarray(sol['x']).reshape(-1)
        if not stats.get('success', False) or not np.all(np.isfinite(z)):
            self.reset()
            return BackendSolution(None, None, None, 0.0, False, 'IPOPT: %s' % status, iterations,
                                   solver_time)
        self._lam_x = np.asarray(sol['lam_x']).reshape(-1)
        self._lam_g = np.asarray(sol['lam_g']).reshape(-1)
        # IPOPT relaxes bounds by ~1e-8; the applied input must respect them exactly.
        U = np.clip(z[inputs], -umax, umax).reshape(N, 3)
        if settings.uses_wheel_polytope:
            U = settings.fit_inputs(U)
        U = settings.rate_limited(U, previous)   # IPOPT's tolerance: the base compares exactly
        slack = np.maximum(np.maximum(z[z_layout.slack_now], z[z_layout.slack_later]), 0.0)
        decay = np.clip(z[z_layout.decay], 0.0, 1.0).reshape(K, M) if self.decay else None
        return BackendSolution(U, slack, decay, max(float(z[z_layout.arena_slack_index]), 0.0),
                               True, status, iterations, solver_time)
