"""Production back-end: sequential convex programming, one (or a few) dense QPs per step.

Around a nominal input sequence U_bar (the shifted previous solution) the states are condensed,
X(U) ~ X_bar + S (U - U_bar), with X_bar the exact rollout of eq. 3 and S its Jacobian (closed form),
and every barrier is linearised at X_bar. The QP matrices come from one CasADi SX Function of the
parameter vector (built once, closed-form O(N^2) condensing) and go, inside one CasADi MX Function
per SCP iteration (build_scp_iteration), into one conic solver built once (daqp or qpOASES),
followed by an SX post-processing Function (exact rollout, nonlinear D-CBF residuals, cost): one
call from Python per QP (test/test_controller_qp.py keeps a readable numpy version of the QP
matrices as the reference the data Function is tested against).
After each solve the nonlinear D-CBF inequality is checked on the exact rollout of the returned
inputs; while it is violated beyond cbf_tolerance (or the inputs moved more than
scp_step_tolerance from the linearisation point) the QP is re-linearised at the new solution, up to
max_iterations solves. The first D-CBF step (k = 0) is never optimistic: x_1 is linear in u_0 and
h is convex, so the linearised constraint implies the nonlinear one there.

Variables z: backend.DecisionLayout (U - U_bar, slack of k = 0, slack of k >= 1, arena slack, w);
rows: backend.ConstraintLayout (D-CBF rows, the arena rows, the wheel polytope, the wheel-speed
rate rows). The linearisation point is first made feasible for every hard row
(ControllerSettings.feasible_guess: input set, then the rate limit from the previous input), so the
QP's zero step satisfies them and the D-CBF and arena rows have slacks: every QP is feasible.
"""
import contextlib
import ctypes
import functools
import os
import sys
import time
from dataclasses import dataclass
from typing import Optional

import casadi as ca
import numpy as np

from mecanum_nav.controller.backend import (COL, BackendBase, BackendSolution, ConstraintLayout,
                                            DecisionLayout, ParameterLayout, dcbf_expression,
                                            planar_step, relaxation_cost, symbolic_barrier,
                                            symbolic_offset, symbolic_step, tracking_cost,
                                            wheel_coefficients)
from mecanum_nav.model import step_heading


QPOASES_SUCCESS = 'Successful return.'  # qpOASES' message for SUCCESSFUL_RETURN
RECENTRED_ITERATIONS = 2
"""Extra SCP iterations allowed while the plan needs slack on the applied step (k = 0)."""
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
    return opts


def _sx_matrix(n_rows, n_cols, entries):
    """Sparse SX matrix from a dict (row, col) -> expression (column-major nonzero order)."""
    keys = sorted(entries, key=lambda rc: (rc[1], rc[0]))
    sparsity = ca.Sparsity.triplet(n_rows, n_cols, [r for r, _ in keys], [c for _, c in keys])
    return ca.SX(sparsity, ca.vertcat(*[ca.SX(entries[k]) for k in keys]))


def _shape_key(N, K, M, Ts, decay_mode):
    return int(N), int(K), int(M), float(Ts), bool(decay_mode)


def qp_data_function(N, K, M, Ts, decay_mode, layout, wheels=False, rate=False):
    """build_qp_data_function, memoised per problem shape: building the expression graph takes
    ~1 s in Python, and a process (a test session, a parameter change back and forth) often needs
    the same shape again. The Function itself is immutable, so sharing it is safe."""
    return _qp_data_function_cached(*_shape_key(N, K, M, Ts, decay_mode), bool(wheels),
                                    bool(rate))


@functools.lru_cache(maxsize=None)
def _qp_data_function_cached(N, K, M, Ts, decay_mode, wheels, rate):
    return build_qp_data_function(N, K, M, Ts, decay_mode, ParameterLayout(N, M), wheels, rate)


class _NominalRollout(object):
    """Exact rollout of the model (``model.rollout``: each displacement rotated by its step's
    midpoint heading phi_m = theta_m + Ts omega_m / 2) under the linearisation point u_bar, and
    the closed-form pieces of its Jacobian: dpos_dv[m] = Ts R2(phi_m) is d p_i / d (v_long_m,
    v_lat_m) for every i > m, and d p_i / d omega_l = lever[i] - offset[l] for l <= i - 1, with
    lever[i] accumulating Ts^2 dR2/dphi (v_long, v_lat) up to step i and offset[l] =
    (lever[l] + lever[l + 1]) / 2 (omega_l turns every later displacement by Ts, its own step's
    by Ts / 2)."""

    def __init__(self, x0, u_bar, N, Ts):
        self.v_long = [u_bar[3 * m] for m in range(N)]
        self.v_lat = [u_bar[3 * m + 1] for m in range(N)]
        self.omega = [u_bar[3 * m + 2] for m in range(N)]
        self.theta, self.px, self.py = [x0[2]], [x0[0]], [x0[1]]
        self.cos_theta, self.sin_theta = [], []
        for m in range(N):
            phi = step_heading(self.theta[m], self.omega[m], Ts)
            c, s = ca.cos(phi), ca.sin(phi)
            self.cos_theta.append(c)
            self.sin_theta.append(s)
            px, py, theta = planar_step(self.px[m], self.py[m], self.theta[m], self.v_long[m],
                                        self.v_lat[m], self.omega[m], Ts, c, s)
            self.px.append(px)
            self.py.append(py)
            self.theta.append(theta)
        c, s = self.cos_theta, self.sin_theta
        self.dpos_dv = [[[Ts * c[m], -Ts * s[m]], [Ts * s[m], Ts * c[m]]] for m in range(N)]
        self.lever = [[0, 0]]
        for m in range(N):
            self.lever.append([
                self.lever[m][0] + Ts * Ts * (-s[m] * self.v_long[m] - c[m] * self.v_lat[m]),
                self.lever[m][1] + Ts * Ts * (c[m] * self.v_long[m] - s[m] * self.v_lat[m])])
        self.offset = [[0.5 * (self.lever[m][d] + self.lever[m + 1][d]) for d in range(2)]
                       for m in range(N)]

    def position(self, k):
        return [self.px[k], self.py[k]]

    def position_row(self, k, weights):
        """Coefficients (dict input index -> expression) of weights . d p_k / d U."""
        coeff = {}
        for m in range(k):
            for a in range(2):
                coeff[3 * m + a] = sum(weights[d] * self.dpos_dv[m][d][a] for d in range(2))
        for l in range(k):
            coeff[3 * l + 2] = sum(weights[d] * (self.lever[k][d] - self.offset[l][d])
                                   for d in range(2))
        return coeff


class _TrackingSuffixSums(object):
    """Sums over i >= j (entry N + 1 is the empty sum) of the weighted tracking terms per axis d:
    weight[j][d] = sum W_i, weight_lever = sum W_i lever_i, weight_error = sum W_i e_i,
    lever_weight_lever = sum lever_i' W_i lever_i, lever_weight_error = sum lever_i' W_i e_i, and
    for the heading heading_weight = sum Wt_i, heading_weight_error = sum Wt_i et_i. With them
    every Hessian entry and gradient component is O(1) (closed-form O(N^2) condensing)."""

    def __init__(self, nominal, parts, N):
        Q, Qf, x_ref = parts['Q'], parts['Q_terminal'], parts['x_ref']
        position_weight = [[Q[0], Q[1]] if i < N else [Qf[0], Qf[1]] for i in range(N + 1)]
        heading_weight = [Q[2] if i < N else Qf[2] for i in range(N + 1)]
        position_error = [[nominal.px[i] - x_ref[i, 0], nominal.py[i] - x_ref[i, 1]]
                          for i in range(N + 1)]
        heading_error = [nominal.theta[i] - x_ref[i, 2] for i in range(N + 1)]
        lever = nominal.lever
        zero2 = [0, 0]
        self.weight = [zero2] * (N + 2)
        self.weight_lever = [zero2] * (N + 2)
        self.weight_error = [zero2] * (N + 2)
        self.lever_weight_lever = [0] * (N + 2)
        self.lever_weight_error = [0] * (N + 2)
        self.heading_weight = [0] * (N + 2)
        self.heading_weight_error = [0] * (N + 2)
        for i in range(N, -1, -1):
            w, e = position_weight[i], position_error[i]
            self.weight[i] = [self.weight[i + 1][d] + w[d] for d in range(2)]
            self.weight_lever[i] = [self.weight_lever[i + 1][d] + w[d] * lever[i][d]
                                    for d in range(2)]
            self.weight_error[i] = [self.weight_error[i + 1][d] + w[d] * e[d] for d in range(2)]
            self.lever_weight_lever[i] = self.lever_weight_lever[i + 1] + sum(
                lever[i][d] * w[d] * lever[i][d] for d in range(2))
            self.lever_weight_error[i] = self.lever_weight_error[i + 1] + sum(
                lever[i][d] * w[d] * e[d] for d in range(2))
            self.heading_weight[i] = self.heading_weight[i + 1] + heading_weight[i]
            self.heading_weight_error[i] = (self.heading_weight_error[i + 1]
                                            + heading_weight[i] * heading_error[i])


def _tracking_hessian_gradient(nominal, sums, N, Ts):
    """Hessian (dict (row, col) -> expression) and gradient (list) of the condensed tracking cost
    over delta U = U - U_bar, from the suffix sums."""
    B, offset = nominal.dpos_dv, nominal.offset
    hessian = {}
    gradient = [0] * (3 * N)
    for m in range(N):
        for l in range(N):
            j = max(m, l) + 1
            if l <= m:  # linear-linear block: symmetric pair computed once
                for a in range(2):
                    for b in range(2):
                        entry = sum(B[m][d][a] * sums.weight[j][d] * B[l][d][b] for d in range(2))
                        hessian[(3 * m + a, 3 * l + b)] = entry
                        hessian[(3 * l + b, 3 * m + a)] = entry
            j = max(m, l) + 1   # p_i depends on v_m for i > m and on omega_l for i > l
            if j <= N:  # linear of step m with omega of step l
                vec = [sums.weight_lever[j][d] - sums.weight[j][d] * offset[l][d]
                       for d in range(2)]
                for a in range(2):
                    entry = sum(B[m][d][a] * vec[d] for d in range(2))
                    hessian[(3 * m + a, 3 * l + 2)] = entry
                    hessian[(3 * l + 2, 3 * m + a)] = entry
            if l > m:
                continue
            # omega-omega: the heading term plus the rotated later displacements.
            j = max(m, l) + 1
            entry = Ts * Ts * sums.heading_weight[max(m, l) + 1]
            if j <= N:
                lever_l, lever_m = offset[l], offset[m]
                entry += (sums.lever_weight_lever[j]
                          - sum(lever_m[d] * sums.weight_lever[j][d] for d in range(2))
                          - sum(sums.weight_lever[j][d] * lever_l[d] for d in range(2))
                          + sum(lever_m[d] * sums.weight[j][d] * lever_l[d] for d in range(2)))
            hessian[(3 * m + 2, 3 * l + 2)] = entry
            hessian[(3 * l + 2, 3 * m + 2)] = entry
        for a in range(2):
            gradient[3 * m + a] = sum(B[m][d][a] * sums.weight_error[m + 1][d] for d in range(2))
        gradient_omega = Ts * sums.heading_weight_error[m + 1] + \
            sums.lever_weight_error[m + 1] - sum(offset[m][d] * sums.weight_error[m + 1][d]
                                                 for d in range(2))
        gradient[3 * m + 2] = gradient_omega
    return hessian, gradient


def _add_input_and_proximal_terms(hessian, gradient, parts, u_bar, n_u):
    """Input weights R, then the Levenberg-Marquardt proximal term relative to the diagonal."""
    R = parts['R']
    rho_relative, rho_absolute = parts['proximal'][0], parts['proximal'][1]
    for i in range(n_u):
        hessian[(i, i)] = hessian[i, i] + R[i % 3]
        gradient[i] = gradient[i] + R[i % 3] * u_bar[i]
        hessian[(i, i)] = hessian[i, i] + 2 * (rho_relative * hessian[i, i] + rho_absolute)


def _add_relaxation_terms(hessian, gradient, parts, z_layout):
    """Quadratic and linear penalties of the D-CBF slacks and the arena slack, P_w (w - 1)^2 of the
    decay rates (gradient at w = 0: the decay rates are absolute variables, not deltas)."""
    for i in range(z_layout.slacks.start, z_layout.slacks.stop):
        hessian[(i, i)] = 2 * parts['slack_weight']
        gradient[i] = parts['slack_linear_weight']
    i = z_layout.arena_slack_index
    hessian[(i, i)] = 2 * parts['arena_slack_weight']
    gradient[i] = parts['arena_slack_weight']
    for i in range(z_layout.decay.start, z_layout.decay.stop):
        hessian[(i, i)] = 2 * parts['P_w']
        gradient[i] = -2 * parts['P_w']


def _dcbf_rows(A, lba, nominal, parts, w_bar, z_layout, rows, N, K, M, Ts, decay_mode):
    """Linearised D-CBF rows: enabled * (h_{k+1} - factor h_k) linearised at the nominal rollout,
    plus the slack of the row, >= 0 (factor = (1 - gamma) w_bar, or 1 - gamma without 'decay'; with
    'decay' the row is linear in w around w_bar's h_k)."""
    one_minus_gamma = 1 - parts['gamma']
    inflation, max_inflation = parts['inflation'], parts['max_inflation']
    dpos_dv, lever, offset = nominal.dpos_dv, nominal.lever, nominal.offset
    for j in range(M):
        obstacle = parts['obstacles'][j, :]
        enabled = obstacle[COL.ENABLED]
        h_bar, grad = [], []  # barrier and its position gradient 2 (p_k - o_j(k)) at the nominal
        for k in range(K + 1):
            h_bar.append(symbolic_barrier(nominal.px[k], nominal.py[k], obstacle, k, Ts, inflation,
                                          max_inflation))
            dx, dy = symbolic_offset(nominal.px[k], nominal.py[k], obstacle, k, Ts)
            grad.append([2 * dx, 2 * dy])
        for k in range(K):
            row = rows.dcbf_row(k, j)
            if decay_mode:
                factor = one_minus_gamma * w_bar[k * M + j]
                A[(row, z_layout.decay_index(k, j))] = -enabled * one_minus_gamma * h_bar[k]
                constant = h_bar[k + 1]
            else:
                factor = one_minus_gamma
                constant = dcbf_expression(h_bar[k + 1], h_bar[k], parts['gamma'])
            # Per input column, with the common factors of both steps pulled out: the inputs of
            # step k reach only p_{k+1} (weights next), earlier ones reach both (weights both).
            next_weights = [enabled * grad[k + 1][d] for d in range(2)]
            if k > 0:
                both_weights = [enabled * (grad[k + 1][d] - factor * grad[k][d]) for d in range(2)]
                lever_term = enabled * (sum(grad[k + 1][d] * lever[k + 1][d] for d in range(2))
                                        - factor * sum(grad[k][d] * lever[k][d] for d in range(2)))
            for m in range(k + 1):
                weights = next_weights if m == k else both_weights
                for a in range(2):
                    A[(row, 3 * m + a)] = (weights[0] * dpos_dv[m][0][a]
                                           + weights[1] * dpos_dv[m][1][a])
            # omega_l reaches p_{k+1} for l <= k (its own step by half) and p_k for l <= k - 1.
            for l in range(k + 1):
                if l == k:
                    A[(row, 3 * l + 2)] = sum(next_weights[d] * (lever[k + 1][d] - offset[k][d])
                                              for d in range(2))
                else:
                    A[(row, 3 * l + 2)] = lever_term - (both_weights[0] * offset[l][0]
                                                        + both_weights[1] * offset[l][1])
            A[(row, z_layout.slack_index(k, j))] = 1
            lba[row] = -enabled * constant


ARENA_SIDES = ((1, 0, 0), (-1, 0, 1), (1, 1, 2), (-1, 1, 3))  # (sign, coordinate, arena index)


def _arena_rows(A, lba, nominal, parts, z_layout, rows, N):
    """sign * p_k(U) + arena slack >= sign * bound for the four sides and k = 1..N."""
    arena = parts['arena']
    for k in range(1, N + 1):
        for side, (sign, coordinate, bound_index) in enumerate(ARENA_SIDES):
            row = rows.arena_row(k, side)
            weights = [sign if coordinate == 0 else 0, sign if coordinate == 1 else 0]
            for column, value in nominal.position_row(k, weights).items():
                A[(row, column)] = value
            A[(row, z_layout.arena_slack_index)] = 1
            lba[row] = sign * arena[bound_index] - sign * nominal.position(k)[coordinate]


def _wheel_rows(A, lba, uba, parts, u_bar, rows, N):
    """-limit <= W u_k <= limit per wheel and step (W: inverse kinematics times r, rows
    (1, -1, -k), (1, 1, k), (1, 1, -k), (1, -1, k) with k = lx + ly), in delta = u - u_bar."""
    limit, k_lever = parts['wheels'][0], parts['wheels'][1]
    for k in range(N):
        for wheel, coefficients in enumerate(wheel_coefficients(k_lever)):
            row = rows.wheel_row(k, wheel)
            nominal_speed = 0
            for component in range(3):
                A[(row, 3 * k + component)] = coefficients[component]
                nominal_speed += coefficients[component] * u_bar[3 * k + component]
            lba[row] = -limit - nominal_speed
            uba[row] = limit - nominal_speed


def _rate_rows(A, lba, uba, parts, u_bar, rows, N):
    """-limit <= W (u_k - u_{k-1}) <= limit per wheel and step k = 0..N-1, u_{-1} the previous
    input (parameter), limit the rim-speed change per step (parameter 'wheel_rate'), in
    delta = u - u_bar: the row of step k has +W on delta_k and -W on delta_{k-1} (k >= 1)."""
    limit, k_lever = parts['wheel_rate'][0], parts['wheels'][1]
    previous = parts['previous_input']
    for k in range(N):
        for wheel, coefficients in enumerate(wheel_coefficients(k_lever)):
            row = rows.rate_row(k, wheel)
            nominal_change = 0
            for component in range(3):
                A[(row, 3 * k + component)] = coefficients[component]
                before = previous[component] if k == 0 else u_bar[3 * (k - 1) + component]
                if k:
                    A[(row, 3 * (k - 1) + component)] = -coefficients[component]
                nominal_change += coefficients[component] * (u_bar[3 * k + component] - before)
            lba[row] = -limit - nominal_change
            uba[row] = limit - nominal_change


def build_qp_data_function(N, K, M, Ts, decay_mode, layout, wheels=False, rate=False):
    """CasADi SX Function (p, u_bar, w_bar) -> (H, g, A, lba, uba) of the condensed SCP-QP in the
    variables z = [U - U_bar | slacks | w] (DecisionLayout), written with the closed-form O(N^2)
    condensing (suffix sums) instead of generic AD, so that one call evaluates in ~0.1 ms and the
    matrices stay CasADi DMs on their way to the conic solver. With wheels the rows include the
    wheel-speed polytope, with rate the wheel-speed rate rows (ConstraintLayout)."""
    p = ca.SX.sym('p', layout.size)
    u_bar = ca.SX.sym('u_bar', 3 * N)
    w_bar = ca.SX.sym('w_bar', K * M if decay_mode else 0)
    parts = layout.split(p)
    z_layout = DecisionLayout(N, K, M, decay_mode)
    rows = ConstraintLayout(N, K, M, wheels, rate)
    nominal = _NominalRollout(parts['x0'], u_bar, N, Ts)
    sums = _TrackingSuffixSums(nominal, parts, N)
    hessian, input_gradient = _tracking_hessian_gradient(nominal, sums, N, Ts)
    _add_input_and_proximal_terms(hessian, input_gradient, parts, u_bar, z_layout.num_inputs)
    gradient = input_gradient + [0] * (z_layout.size - z_layout.num_inputs)
    _add_relaxation_terms(hessian, gradient, parts, z_layout)
    A, lba, uba = {}, [0] * rows.size, [ca.inf] * rows.size
    _dcbf_rows(A, lba, nominal, parts, w_bar, z_layout, rows, N, K, M, Ts, decay_mode)
    _arena_rows(A, lba, nominal, parts, z_layout, rows, N)
    if wheels:
        _wheel_rows(A, lba, uba, parts, u_bar, rows, N)
    if rate:
        _rate_rows(A, lba, uba, parts, u_bar, rows, N)
    return ca.Function('mpc_dcbf_qp_data', [p, u_bar, w_bar],
                       [_sx_matrix(z_layout.size, z_layout.size, hessian), ca.vertcat(*gradient),
                        _sx_matrix(rows.size, z_layout.size, A), ca.vertcat(*lba),
                        ca.vertcat(*uba)],
                       ['p', 'u_bar', 'w_bar'], ['h', 'g', 'a', 'lba', 'uba'],
                       {'cse': True})   # shared subexpressions once: ~20 % faster


def post_function(N, K, M, Ts, decay_mode, layout):
    """build_post_function, memoised per problem shape like qp_data_function."""
    return _post_function_cached(*_shape_key(N, K, M, Ts, decay_mode))


@functools.lru_cache(maxsize=None)
def _post_function_cached(N, K, M, Ts, decay_mode):
    return build_post_function(N, K, M, Ts, decay_mode, ParameterLayout(N, M))


def build_post_function(N, K, M, Ts, decay_mode, layout):
    """CasADi SX Function (p, u_bar, z, umax) -> one flat vector with everything the SCP loop needs
    from a QP solution z: the clipped inputs U, slacks, decay rates, the exact rollout X of eq. 3,
    the nonlinear D-CBF residuals r (+inf for switched-off slots) and barrier values h, the
    violation max(-r - slack), the largest input change, the true cost of the plan and its
    tracking part (the same quantities as model.rollout, barrier.barrier_along,
    backend.slot_residuals and backend.numeric_cost, which the tests compare against) and z itself
    (to detect a non-finite solution, which fmin/fmax would hide). Evaluating them inside the
    CasADi call saves the numpy work and conversions of a Python post-processing (~0.2 ms per QP)."""
    p = ca.SX.sym('p', layout.size)
    u_bar = ca.SX.sym('u_bar', 3 * N)
    z_layout = DecisionLayout(N, K, M, decay_mode)
    z = ca.SX.sym('z', z_layout.size)
    umax = ca.SX.sym('umax', z_layout.num_inputs)
    parts = layout.split(p)
    U = ca.fmin(ca.fmax(u_bar + z[z_layout.inputs], -umax), umax)
    # One slack per slot: the larger of its applied-step and later-step slacks.
    slack = ca.fmax(ca.fmax(z[z_layout.slack_now], z[z_layout.slack_later]), 0)
    arena_slack = ca.fmax(z[z_layout.arena_slack_index], 0)
    decay = ca.fmin(ca.fmax(z[z_layout.decay], 0), 1)
    X = [parts['x0']]
    for k in range(N):
        X.append(symbolic_step(X[-1], U[3 * k:3 * k + 3], Ts))
    h = [[None] * M for _ in range(N + 1)]
    r = [[None] * M for _ in range(K)]
    violation = ca.SX(0)
    true_slack = []
    for j in range(M):
        ob = parts['obstacles'][j, :]
        for k in range(N + 1):
            h[k][j] = symbolic_barrier(X[k][0], X[k][1], ob, k, Ts, parts['inflation'],
                                       parts['max_inflation'])
        needed = ca.SX(0)
        enabled = ob[COL.ENABLED] > 0.5
        for k in range(K):
            residual = dcbf_expression(h[k + 1][j], h[k][j], parts['gamma'],
                                       decay[k * M + j] if decay_mode else 1)
            needed = ca.fmax(needed, ca.if_else(enabled, -residual, 0))
            violation = ca.fmax(violation, ca.if_else(enabled, -residual - slack[j], 0))
            r[k][j] = ca.if_else(enabled, residual, ca.inf)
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
                       ['p', 'u_bar', 'z', 'umax'], ['out'], {'cse': True})


class PostLayout(object):
    """Slices of the flat output vector of build_post_function."""

    def __init__(self, N, K, M, n_w):
        z_size = DecisionLayout(N, K, M, n_w > 0).size
        sizes = [('U', 3 * N), ('slack', M), ('arena_slack', 1), ('decay', n_w),
                 ('X', 3 * (N + 1)), ('r', K * M), ('h', (N + 1) * M), ('violation', 1),
                 ('step', 1), ('merit', 1), ('tracking', 1), ('z', z_size)]
        offset = 0
        for name, size in sizes:
            setattr(self, name, slice(offset, offset + size))
            offset += size
        self.size = offset


def build_scp_iteration(data, post, conic, z_layout, N):
    """One MX Function of one flat input [p | u_bar | w_bar | bounds] to the flat output of the
    post Function: QP data, trust-region bounds, the conic solve and the post-processing in one
    call, bounds = (v_max, omega_max, trust_region_v, trust_region_omega). QpBackend evaluates it
    through Function.buffer() on preallocated numpy arrays: no numpy <-> CasADi conversion at all
    (a normal call converts every argument and result, ~10 us each); the conic's stats stay
    readable through the buffer."""
    n_p, n_u, n_w, n_z = data.size1_in(0), z_layout.num_inputs, z_layout.num_decay, z_layout.size
    inp = ca.MX.sym('in', n_p + n_u + n_w + 4)
    p, u_bar, w_bar, bounds = ca.vertsplit(inp, [0, n_p, n_p + n_u, n_p + n_u + n_w,
                                                 n_p + n_u + n_w + 4])
    umax = ca.repmat(ca.vertcat(bounds[0], bounds[0], bounds[1]), N, 1)
    # The linearisation point: the guess clipped to the input bounds, decay rates to [0, 1].
    u_bar = ca.fmin(ca.fmax(u_bar, -umax), umax)
    w_bar = ca.fmin(ca.fmax(w_bar, 0), 1)
    H, g, A, lba, uba = data(p, u_bar, w_bar)
    radius = ca.repmat(ca.vertcat(bounds[2], bounds[2], bounds[3]), N, 1)
    n_relaxations = n_z - n_u
    # Slacks >= 0; decay rates in [0, 1]: w > 1 would relax the row where h(x_k) < 0.
    lbz = ca.vertcat(ca.fmax(-umax, u_bar - radius) - u_bar, ca.DM.zeros(n_relaxations))
    ubz = ca.vertcat(ca.fmin(umax, u_bar + radius) - u_bar, ca.DM.inf(n_relaxations - n_w),
                     ca.DM.ones(n_w))
    z_guess = ca.vertcat(ca.DM.zeros(n_z - n_w), w_bar)
    sol = conic(h=H, g=g, a=A, lba=lba, uba=uba, lbx=lbz, ubx=ubz, x0=z_guess)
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


@dataclass
class ScpIterate:
    """One SCP iterate read from the fused iteration's output: the clipped plan, its relaxations,
    exact rollout, nonlinear D-CBF residuals r (K, M) and barrier h (N+1, M), the violation beyond
    its slack, the largest input change from the linearisation point, the true cost (merit) and
    its tracking part."""
    U: np.ndarray
    slack: np.ndarray
    decay: Optional[np.ndarray]
    arena_slack: float
    X: np.ndarray
    residual: np.ndarray
    barrier: np.ndarray
    violation: float
    step: float
    merit: float
    tracking_cost: float
    tolerance: float

    @property
    def feasible(self):
        """The plan satisfies the nonlinear D-CBF up to its slack."""
        return self.violation <= self.tolerance

    @property
    def slack_now(self):
        """Relaxation the applied step (k = 0) needs beyond the tolerance [m^2] (0 if none)."""
        needed = float(np.max(-self.residual[0], initial=0.0)) if self.residual.size else 0.0
        return needed if needed > self.tolerance else 0.0

    def ranking(self):
        """Sort key of the iterate to keep: the least slack on the applied step (the step the
        robot executes), then feasible (else the smallest violation beyond its slack), then the
        lowest true cost."""
        return (self.slack_now, 0.0 if self.feasible else self.violation, self.merit)


class _Lane:
    """One QP solver instance with its fused SCP iteration and the iteration's buffer on
    preallocated arrays, plus what it remembers between solves: whether it is warm (solved
    before, so one SCP iteration suffices), the bounds written into its inputs, and whether the
    first evaluation (qpOASES' banner) is still to come."""

    def __init__(self, solver, iteration, num_parameters, num_inputs, num_decay, num_out):
        self.solver, self.iteration = solver, iteration
        self.inputs = np.zeros(num_parameters + num_inputs + num_decay + 4)
        self.inputs_u = self.inputs[num_parameters:num_parameters + num_inputs]
        self.inputs_w = self.inputs[num_parameters + num_inputs:
                                    num_parameters + num_inputs + num_decay]
        self.out = np.zeros(num_out)
        # The buffer keeps raw pointers into these two arrays: they are written in place only,
        # never rebound, and live as long as the buffer (both are attributes of this lane).
        with _c_stdout_silenced():   # the solver memory is created here: banner again
            self.buffer, self.evaluate = iteration.buffer()
        self.buffer.set_arg(0, memoryview(self.inputs))
        self.buffer.set_res(0, memoryview(self.out))
        self.first_evaluation = True
        self.bounds_key = None
        self.warm = False


class QpBackend(BackendBase):
    """Condensed SCP-QP of the MPC-DCBF problem for fixed N, Ts, slots and relaxation."""

    keeps_lane_state = True

    def __init__(self, settings, num_slots):
        BackendBase.__init__(self, settings, num_slots)
        N, M, K = self.N, self.M, self.K
        self.z_layout = DecisionLayout(N, K, M, self.decay)
        wheels, rate = settings.uses_wheel_polytope, settings.uses_wheel_rate_limit
        self.rows = ConstraintLayout(N, K, M, wheels, rate)
        self._data = qp_data_function(N, K, M, self.Ts, self.decay, self.layout, wheels, rate)
        self._conic_options = _conic_options(self.name, settings)
        self._post_layout = PostLayout(N, K, M, self.z_layout.num_decay)
        self._post = post_function(N, K, M, self.Ts, self.decay, self.layout)
        self._lanes = []
        self._use_lane(0)
        self.reset()

    def _new_lane(self, number):
        """A lane: a QP solver instance of its own (the active-set solvers keep their working set
        in the instance, and a hot start from another topology's set is as slow as a cold solve),
        the fused iteration around it, and its buffer on preallocated arrays."""
        with _c_stdout_silenced():   # qpOASES' banner (see _c_stdout_silenced)
            solver = ca.conic('mpc_dcbf_qp_%d' % number, self.name,
                              {'h': self._data.sparsity_out('h'), 'a': self._data.sparsity_out('a')},
                              dict(self._conic_options))
        iteration = build_scp_iteration(self._data, self._post, solver, self.z_layout, self.N)
        return _Lane(solver, iteration, self.layout.size, self.z_layout.num_inputs,
                     self.z_layout.num_decay, self._post_layout.size)

    def _renew_current_lane(self):
        """Replace the current lane's solver by a fresh one: after a failed QP, qpOASES refuses
        every later hot start ("Unable to perform homotopy as previous QP is not solved"), so
        without this one failure would leave the controller on its fallback for good."""
        fresh = self._new_lane(self._lane_index)
        fresh.inputs[:] = self._lane.inputs
        self._lanes[self._lane_index] = self._lane = fresh

    def _use_lane(self, index):
        """Switch to lane ``index`` (created on first use): the applied plan solves on lane 0,
        each homotopy alternative on a lane of its own (see _new_lane)."""
        while len(self._lanes) <= index:
            self._lanes.append(self._new_lane(len(self._lanes)))
        self._lane_index, self._lane = index, self._lanes[index]

    def swap_lanes(self, a, b):
        """Exchange lanes a and b (their solver instances, working sets and warm-start state)."""
        current = self._lane_index
        self._use_lane(max(a, b))   # both exist
        self._lanes[a], self._lanes[b] = self._lanes[b], self._lanes[a]
        self._use_lane(current)

    def prepare_lanes(self, count):
        """Create lanes 0 .. count-1 now (each builds a QP solver instance)."""
        current = self._lane_index
        self._use_lane(max(count, 1) - 1)
        self._use_lane(current)

    def _bounds(self, settings):
        """Input bounds (the input set's bounding box: linear, omega) and trust region
        (trust_region_v, trust_region_omega) into the iteration's input vector when changed."""
        v_bound, _, omega_bound = settings.input_bounds
        key = (v_bound, omega_bound, settings.scp_trust_region_v, settings.scp_trust_region_omega)
        if key != self._lane.bounds_key:
            self._lane.inputs[-4:] = key
            self._lane.bounds_key = key

    def reset(self):
        """Forget the warm start of every lane (the next solve of each is a cold one)."""
        for lane in self._lanes:
            lane.warm = False

    def renew_solvers(self):
        """A fresh solver instance on every lane created so far (about 7 ms each here), inputs
        cleared: what a new back-end would have (BackendBase.renew_solvers)."""
        self._lanes = [self._new_lane(number) for number in range(len(self._lanes))]
        self._lane = self._lanes[self._lane_index]

    def component_times(self, repeats=200):
        """Median wall time [s] of one evaluation of the QP data Function ('qp_data') and of the
        rollout / nonlinear D-CBF check Function ('rollout_check') on lane 0's current inputs,
        each on a buffer of its own (the fused iteration evaluates both inside one call, so the
        benchmark's profile subtracts them from the iteration's time to get the solve's)."""
        lane = self._lanes[0]
        n_p, n_u, n_w = self.layout.size, self.z_layout.num_inputs, self.z_layout.num_decay
        inputs = lane.inputs
        bounds = inputs[-4:]
        umax = np.tile([bounds[0], bounds[0], bounds[1]], self.N)
        u_bar = np.clip(inputs[n_p:n_p + n_u], -umax, umax)
        data_args = [inputs[:n_p].copy(), u_bar, np.clip(inputs[n_p + n_u:n_p + n_u + n_w], 0, 1)]
        data_out = [np.zeros(self._data.nnz_out(i)) for i in range(self._data.n_out())]
        post_args = [inputs[:n_p].copy(), u_bar, lane.out[self._post_layout.z].copy(), umax]
        post_out = [np.zeros(self._post.nnz_out(0))]
        times = {}
        for name, function, args, out in (('qp_data', self._data, data_args, data_out),
                                          ('rollout_check', self._post, post_args, post_out)):
            buffer, evaluate = function.buffer()
            for i, value in enumerate(args):
                buffer.set_arg(i, memoryview(value))
            for i, value in enumerate(out):
                buffer.set_res(i, memoryview(value))
            evaluate()
            samples = []
            for _ in range(int(repeats)):
                t0 = time.perf_counter()
                evaluate()
                samples.append(time.perf_counter() - t0)
            times[name] = float(np.median(samples))
        return times

    def _evaluate_iteration(self, u_bar, w_bar):
        """One fused SCP iteration at the linearisation point; returns (success, status)."""
        self._lane.inputs_u[:] = u_bar
        if self.decay:
            self._lane.inputs_w[:] = w_bar
        if self._lane.first_evaluation:
            with _c_stdout_silenced():
                self._lane.evaluate()
            self._lane.first_evaluation = False
        else:
            self._lane.evaluate()
        if self.name == 'qpoases' and self._lane.buffer.ret() == 0:
            # CasADi's qpOASES interface returns non-zero exactly when qpOASES did not return
            # SUCCESSFUL_RETURN (tested); reading the stats dictionary after an evaluation costs
            # ~40 us, so it is read only when something went wrong.
            return True, QPOASES_SUCCESS
        stats = self._lane.buffer.stats()
        status = stats.get('return_status', 'unknown')
        if self.name == 'daqp':
            status = DAQP_EXIT_FLAGS.get(status, status)
        return bool(stats.get('success', False)), str(status)

    def _read_iterate(self, out, tolerance):
        """The ScpIterate in a copy of the iteration's output vector."""
        N, M, K, lay = self.N, self.M, self.K, self._post_layout
        violation, step, merit, tracking = out[lay.violation.start:lay.tracking.stop]
        return ScpIterate(
            U=out[lay.U].reshape(N, 3), slack=out[lay.slack],
            decay=out[lay.decay].reshape(K, M) if self.decay else None,
            arena_slack=float(out[lay.arena_slack][0]), X=out[lay.X].reshape(N + 1, 3),
            residual=out[lay.r].reshape(K, M), barrier=out[lay.h].reshape(N + 1, M),
            violation=float(violation), step=float(step), merit=float(merit),
            tracking_cost=float(tracking), tolerance=tolerance)

    def solve(self, p, settings, U_guess, w_guess, lane=0):
        """BackendBase.solve: SCP iterations on ``lane``'s QP solver instance, within
        settings.qp_time_limit of the thread's CPU time (else an overrun: no plan, ``overrun``
        set)."""
        t_start = time.thread_time()
        if lane != self._lane_index:
            self._use_lane(lane)
        self._bounds(settings)
        self._lane.inputs[:self.layout.size] = p
        # The linearisation point inside the input set and the rate limit (module docstring).
        previous = p[self.layout.slices['previous_input']]
        U_guess, previous = settings.feasible_guess(U_guess, previous)
        self._lane.inputs[self.layout.slices['previous_input']] = previous
        u_bar = U_guess.reshape(-1)
        w_bar = np.asarray(w_guess, dtype=float).reshape(-1) if self.decay else None
        status, solver_time, iterates = 'not solved', 0.0, []
        # Without a warm start (after reset) the linearisation point is the controller's heuristic
        # guess; one more iteration there is cheap insurance (the first QPs are the slowest:
        # qpOASES starts from an empty active set).
        cold = not self._lane.warm
        self._lane.warm = True
        max_iterations = max(settings.max_iterations, 2) if cold else settings.max_iterations
        # A plan that violates the nonlinear D-CBF gets up to as many extra iterations again; one
        # that needs slack on the applied step gets RECENTRED_ITERATIONS more, each re-linearised
        # at the previous iterate (the trust region moves with it: from a full-speed plan one
        # iteration can only stop, the next one can reverse).
        limit = 2 * max_iterations + RECENTRED_ITERATIONS
        if lane != 0:
            # A homotopy alternative: one QP per control step (real-time iteration in its own
            # topology); it is applied only when that QP's plan is feasible, so its correction
            # iterations are not needed to keep the robot safe, and they would double the step.
            max_iterations = limit = settings.max_iterations
        for iterations in range(1, limit + 1):
            # QP data, trust region around the linearisation point (the kinematics are far from
            # linear in the heading, so a Gauss-Newton step in omega alone would swing
            # bang-bang), the QP and the exact rollout / nonlinear D-CBF check of its inputs.
            t0 = time.perf_counter()
            success, status = self._evaluate_iteration(u_bar, w_bar)
            solver_time += time.perf_counter() - t0
            out = self._lane.out.copy()  # the buffer is overwritten by the next iteration
            if not success or not np.isfinite(out[self._post_layout.z]).all():
                if iterates:
                    # A later QP failed: an earlier iterate is still a valid plan.
                    status = 'QP %s failed at iteration %d (%s); earlier iterate kept' % (
                        self.name, iterations, status)
                    iterations -= 1
                    break
                try:   # kept for diagnosis: the renewed lane has no stats yet
                    self.last_failure_stats = self._lane.buffer.stats()
                except RuntimeError:
                    self.last_failure_stats = {}
                self._renew_current_lane()   # a fresh solver, cold: see _renew_current_lane
                return BackendSolution(None, None, None, 0.0, False,
                                       'QP %s: %s' % (self.name, status), iterations, solver_time)
            time_limit = settings.qp_time_limit
            if time_limit is not None and not cold and \
                    time.thread_time() - t_start > time_limit:
                # Late: whatever this solve found, the step is over; the caller applies the
                # shifted previous plan (MpcController._fallback). A cold solve has no previous
                # plan to shift (and builds the solver's first working set): not limited.
                solution = BackendSolution(
                    None, None, None, 0.0, False, 'QP %s: time limit %.3g s exceeded at iteration '
                    '%d (%.3g s CPU)' % (self.name, time_limit, iterations, time.thread_time() - t_start),
                    iterations, solver_time)
                solution.overrun = True
                return solution
            iterate = self._read_iterate(out, settings.cbf_tolerance)
            iterates.append(iterate)
            converged = iterate.step <= settings.scp_step_tolerance
            done = iterate.feasible and (converged or iterations >= max_iterations)
            if iterate.slack_now == 0.0 and (done or iterations >= 2 * max_iterations):
                break
            u_bar = out[self._post_layout.U]
            if self.decay:
                w_bar = out[self._post_layout.decay]
        # Keep the iterate that satisfies the nonlinear D-CBF (up to its slack) at the lowest
        # true cost; if none does, the one with the smallest violation.
        best = min(iterates, key=ScpIterate.ranking) if len(iterates) > 1 else iterates[-1]
        # The QP meets the polytope and rate rows to its tolerance; the base compares exactly.
        if settings.uses_wheel_polytope:
            best.U = settings.fit_inputs(best.U)
        best.U = settings.rate_limited(best.U, previous)
        solution = BackendSolution(best.U, best.slack, best.decay, best.arena_slack, True, status,
                                   iterations, solver_time)
        solution.X, solution.residual, solution.barrier = best.X, best.residual, best.barrier
        solution.tracking_cost = best.tracking_cost
        return solution
