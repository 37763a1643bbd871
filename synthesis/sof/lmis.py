"""The LMIs of the two-step static output-feedback heuristic, compiled once per structure.

Notation of the SEA paper (eqs. 18-27), for bounds :math:`k` on channels
:math:`z_k \\leftarrow w_k` and the decay-margin loop :math:`(A_s, B_s, C_s)`.
Every performance output is pre-scaled by :math:`1/\\gamma_k`, so
:math:`\\Pi_k = \\mathrm{diag}(I, -I)` (eq. 14 divided by :math:`\\gamma_k^2`).

**Full-information step** (eqs. 24-26). With :math:`\\bar A = A + B_u K_1`,
:math:`\\bar B_k = B_{w_k} + B_u K_{2,k}`, :math:`\\bar C_k = C_k + D_{ku} K_1`,
:math:`\\bar D_k = D_{kw} + D_{ku} K_{2,k}` and the change of variables
:math:`R = K_1 F`:

.. math::

    \\Xi_k + \\Upsilon_k + \\Upsilon_k^T < 0, \\quad
    \\Upsilon_k = \\begin{bmatrix} I & 0 \\\\ I & 0 \\\\ 0 & I \\\\ 0 & 0 \\end{bmatrix}
    \\begin{bmatrix} -F & AF + B_u R & 0 & \\bar B_k \\\\
                     0 & C_k F + D_{ku} R & -I & \\bar D_k \\end{bmatrix},
    \\quad \\Xi_k = \\mathrm{diag}(\\Phi\\otimes\\tilde P_k + \\Psi_k\\otimes\\tilde Q_k,\\ \\Pi_k),

(for discrete time the second row of the left factor is zero, see
:func:`_multiplied`), a sufficient condition: on the kernel of the right factor (the closed-loop
dynamics in the coordinates :math:`\\xi = \\mathrm{diag}(F, F, I, I)\\eta`) it
is the GKYP inequality (13) with :math:`P = F^{-T}\\tilde P F^{-1}`. The
paper's text garbles eq. (25); this reading is the one that makes Lemma 5
follow from Finsler's lemma. The same :math:`F, R` give plant stability
(:math:`\\Phi\\otimes\\tilde P_s`, eq. 24b), and a separate pair
:math:`F_s, R_s` gives a state feedback of the decay loop with
:math:`\\Phi_\\sigma = [0\\ 1; 1\\ 2\\sigma]` (its first multiplier).

**Iteration** (eq. 27). With the multipliers :math:`\\hat M_k = [K_1\\ K_{2,k}\\ -I]`,
:math:`\\hat M_s = [K_{1s}\\ -I]` fixed and :math:`N_k = [Y C_y\\ Y D_{yw,k}\\ -X]`,
:math:`N_s = [Y C_s\\ -X]`:

.. math::

    W_k^T \\Xi_k W_k - \\hat M_k^T N_k - N_k^T \\hat M_k < \\varepsilon \\hat I_k, \\qquad
    W_s^T (\\Phi_\\sigma\\otimes P_s) W_s - \\hat M_s^T N_s - N_s^T \\hat M_s
    < \\varepsilon \\hat I_s,

minimizing :math:`\\varepsilon`; at :math:`\\varepsilon \\le 0` the gain
:math:`K = X^{-1} Y` satisfies every bound and the decay margin (restrict the
inequalities to :math:`u = K y`). :math:`X` is a full square matrix with
:math:`X + X^T > 0` (the paper's diagonal :math:`X` matters only for
structured gains). The :math:`\\Pi` part enters by a Schur complement.

**Discrete time** (plant sampled with period :math:`T`): the same LMIs with
:math:`\\Phi = [1\\ 0; 0\\ -1]` and the discrete :math:`\\Psi`
(:class:`~hinfblocks.synthesis.systems.frequency_range.FrequencyRange`); the decay
margin becomes the disk :math:`|\\lambda| \\le \\rho = e^{-\\sigma T}`,
:math:`\\Phi_\\rho = [1\\ 0; 0\\ -\\rho^2]`, and the plant-stability
multiplier of (24b) is :math:`\\Phi`.

**Several plants at once** (:class:`IterationLmi` with ``n_plants > 1``): one
set of LMIs per plant, each with its own :math:`P_k, Q_k, P_s` and
multipliers, and one :math:`X, Y, \\varepsilon` for all of them, so that
:math:`K = X^{-1}Y` meets every bound on every plant at :math:`\\varepsilon \\le 0`.

Plant data, bounds, bands and multipliers are cvxpy Parameters: a problem is
compiled once per *structure* (sizes, range kinds, domain, number of plants)
and re-solved.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from ..lmi.blocks import RangeParameters, embed, hermitian_variable, kyp_form, q_positive, xi_form
from ..lmi.sdp import (
    STRICT_MARGIN,
    CompiledCache,
    SolverStats,
    negative_definite,
    positive_definite,
    solve,
)

__all__ = ["FullInformationLmi", "IterationLmi", "BoundParameters", "SolveSession",
           "full_information_lmi", "iteration_lmi", "structure", "decay_parameter",
           "EPSILON_FLOOR", "FI_VARIABLE_BOUND"]

#: Lower bound on ε in the iteration: once ε <= 0 the iteration stops, and the
#: floor keeps the SDP bounded (its LMIs are homogeneous in X, Y, P, Q otherwise).
EPSILON_FLOOR = -1.0


#: Frobenius-norm bound on the full-information step's variables. Without it
#: the feasible set can be unbounded with solutions only "at infinity" (gains
#: growing without limit), where Clarabel stops with a numerical error; such
#: multipliers are useless for step 2 anyway. Balanced realizations and
#: outputs scaled by 1/γ keep useful solutions far below this.
FI_VARIABLE_BOUND = 1e4


def _selector(columns: tuple[int, ...], total: int) -> np.ndarray:
    S = np.zeros((total, len(columns)))
    S[list(columns), range(len(columns))] = 1.0
    return S


def _block_diag(blocks):
    sizes = [b.shape[0] for b in blocks]
    rows = []
    for i, block in enumerate(blocks):
        row = [block if j == i else np.zeros((sizes[i], sizes[j])) for j in range(len(blocks))]
        rows.append(row)
    return cp.bmat(rows)


class BoundParameters:
    """Parameters of one bound's channel (outputs pre-scaled by 1/γ_k)."""

    def __init__(self, kind: str, discrete: bool, n: int, m: int, ny: int, p: int, w: int):
        self.rp = RangeParameters(kind, discrete)
        self.Bw = cp.Parameter((n, w))
        self.Cz = cp.Parameter((p, n))
        self.Dzw = cp.Parameter((p, w))
        self.Dzu = cp.Parameter((p, m))
        self.Dyw = cp.Parameter((ny, w))

    def set(self, channel, gamma: float):
        self.rp.set(channel.bound.range)
        self.Bw.value = channel.Bw
        self.Cz.value = channel.Cz / gamma
        self.Dzw.value = channel.Dzw / gamma
        self.Dzu.value = channel.Dzu / gamma
        self.Dyw.value = channel.Dyw


def _phi_block(X, discrete: bool, decay=None):
    """:math:`\\Phi\\otimes X`, or its decay form (:math:`\\Phi_\\sigma`, :math:`\\Phi_\\rho`).

    ``decay`` is the Parameter :math:`2\\sigma` (continuous) or :math:`\\rho^2`
    (discrete); None for plain stability.
    """
    n = X.shape[0]
    zero = np.zeros((n, n))
    if discrete:
        last = -X if decay is None else -decay * X
        return cp.bmat([[X, zero], [zero, last]])
    return cp.bmat([[zero, X], [X, zero if decay is None else decay * X]])


def _multiplied(left, right, discrete: bool):
    """:math:`U[\\,-F\\ \\ AF + B_uR\\,]` with the fixed multiplier :math:`U`.

    Continuous time :math:`U = [I; I]` (eq. 25). Discrete time
    :math:`U = [I; 0]` (the multiplier of de Oliveira et al.'s extended
    stability LMI): with :math:`[I; I]` the scalar test
    :math:`[p - 2g,\\ (a-1)g;\\ (a-1)g,\\ 2ag - p] < 0` has a determinant at
    most 0 for every :math:`p, g` whatever the pole :math:`a` (and the SEA's
    discrete full-information LMI was infeasible at every level with it).
    """
    n = left.shape[0]
    zero = np.zeros((n, left.shape[1] + right.shape[1]))
    if discrete:
        return cp.bmat([[left, right], [zero[:, :left.shape[1]], zero[:, left.shape[1]:]]])
    return cp.bmat([[left, right], [left, right]])


def decay_parameter(sigma: float, sample_time: float | None) -> float:
    """The value of the decay Parameter: :math:`2\\sigma`, or :math:`\\rho^2 = e^{-2\\sigma T}`."""
    return 2.0 * sigma if sample_time is None else float(np.exp(-2.0 * sigma * sample_time))


class FullInformationLmi:
    """Eqs. (24)-(26) for a structure: a feasibility problem at given levels.

    The level cannot be minimized in one SDP here: the fixed multiplier
    ``-I`` on the z row bounds the normalized Π block by 2 whatever γ is, so
    :func:`~hinfblocks.synthesis.sof.full_information_level` bisects instead.
    """

    def __init__(self, n, m, ny, ns, nw, bounds, discrete=False):
        self.A = cp.Parameter((n, n))
        self.Bu = cp.Parameter((n, m))
        self.As = cp.Parameter((ns, ns))
        self.Bs = cp.Parameter((ns, m))
        self.decay = cp.Parameter(nonneg=True)
        self.F = cp.Variable((n, n))
        self.R = cp.Variable((m, n))
        self.K2 = cp.Variable((m, nw))
        self.bounds = []
        constraints = []
        AFBR = self.A @ self.F + self.Bu @ self.R
        for index, (kind, p, w, columns) in enumerate(bounds):
            bp = BoundParameters(kind, discrete, n, m, ny, p, w)
            self.bounds.append(bp)
            cplx = kind == "middle"
            P = hermitian_variable(n, cplx, f"Pt{index}")
            Q = hermitian_variable(n, cplx, f"Qt{index}") if kind != "full" else None
            K2k = self.K2 @ _selector(columns, nw)
            Bbar = bp.Bw + self.Bu @ K2k
            Cbar = bp.Cz @ self.F + bp.Dzu @ self.R
            Dbar = bp.Dzw + bp.Dzu @ K2k
            zn, zp, zw = np.zeros((n, p)), np.zeros((p, n)), np.zeros((w, n))
            second = ([np.zeros((n, n)), np.zeros((n, n)), zn, np.zeros((n, w))] if discrete
                      else [-self.F, AFBR, zn, Bbar])
            ups = cp.bmat([
                [-self.F, AFBR, zn, Bbar],
                second,
                [zp, Cbar, -np.eye(p), Dbar],
                [zw, zw, np.zeros((w, p)), np.zeros((w, w))],
            ])
            xi_re, xi_im = xi_form(P, Q, rp=bp.rp)
            lhs = _block_diag([xi_re, np.eye(p), -np.eye(w)]) + ups + ups.T
            im = None if xi_im is None else _block_diag([xi_im, np.zeros((p, p)), np.zeros((w, w))])
            constraints.append(negative_definite(embed(lhs, im)))
            if Q is not None:
                constraints.append(q_positive(Q))
        # eq. (24b): the full-information loop is stable (same F, R).
        Ps = cp.Variable((n, n), symmetric=True)
        ups_s = _multiplied(-self.F, AFBR, discrete)
        constraints += [
            negative_definite(_phi_block(Ps, discrete) + ups_s + ups_s.T),
            positive_definite(Ps),
        ]
        # The decay loop's own state feedback with the margin (first multiplier K_1s).
        self.Fs = cp.Variable((ns, ns))
        self.Rs = cp.Variable((m, ns))
        Pd = cp.Variable((ns, ns), symmetric=True)
        AFs = self.As @ self.Fs + self.Bs @ self.Rs
        ups_d = _multiplied(-self.Fs, AFs, discrete)
        constraints += [
            negative_definite(_phi_block(Pd, discrete, self.decay) + ups_d + ups_d.T),
            positive_definite(Pd),
        ]
        decision = [self.F, self.R, self.K2, self.Fs, self.Rs, Ps, Pd]
        constraints += [cp.norm(v, "fro") <= FI_VARIABLE_BOUND for v in decision]
        self.problem = cp.Problem(cp.Minimize(0), constraints)

    def set(self, problem, gammas, loop, sigma):
        self.A.value = problem.plant.A
        self.Bu.value = problem.Bu
        self.As.value = loop.A
        self.Bs.value = loop.B
        self.decay.value = decay_parameter(sigma, problem.sample_time)
        for bp, channel, gamma in zip(self.bounds, problem.channels(), gammas, strict=True):
            bp.set(channel, gamma)

    def gains(self):
        """``(K1, K2, K1s)`` from the solution (K1 = R F⁻¹, K1s = R_s F_s⁻¹)."""
        K1 = np.linalg.solve(self.F.value.T, self.R.value.T).T
        K1s = np.linalg.solve(self.Fs.value.T, self.Rs.value.T).T
        return K1, self.K2.value, K1s


class _PlantIteration:
    """The Parameters and LMIs of eq. (27) for one plant, given the shared X, Y, ε."""

    def __init__(self, n, m, ny, ns, nw, bounds, discrete, X, Y, epsilon, decay, constraints,
                 tag):
        self.AB = []
        self.Cy = cp.Parameter((ny, n))
        self.Cs = cp.Parameter((ny, ns))
        self.ABs = cp.Parameter((ns, ns + m))
        self.K1 = cp.Parameter((m, n))
        self.K2 = cp.Parameter((m, nw))
        self.K1s = cp.Parameter((m, ns))
        Nx = cp.Variable((m, n))
        Ns = cp.Variable((m, ns))
        constraints += [Nx == Y @ self.Cy, Ns == Y @ self.Cs]
        self.bounds = []
        for index, (kind, p, w, columns) in enumerate(bounds):
            bp = BoundParameters(kind, discrete, n, m, ny, p, w)
            self.bounds.append(bp)
            cplx = kind == "middle"
            k = n + w + m
            AB = cp.Parameter((n, k))
            self.AB.append(AB)
            P = hermitian_variable(n, cplx, f"P{tag}_{index}")
            Q = hermitian_variable(n, cplx, f"Q{tag}_{index}") if kind != "full" else None
            E = np.hstack([np.eye(n), np.zeros((n, w + m))])
            re, im = kyp_form(AB, E, P, Q, bp.rp, constraints)
            Nw = cp.Variable((m, w))
            constraints.append(Nw == Y @ bp.Dyw)
            M_hat = cp.hstack([self.K1, self.K2 @ _selector(columns, nw), -np.eye(m)])
            N = cp.hstack([Nx, Nw, -X])
            w_block = np.zeros((k, k))
            w_block[n:n + w, n:n + w] = np.eye(w)
            eye_hat = np.zeros((k, k))
            eye_hat[:n + w, :n + w] = np.eye(n + w)
            CDg = cp.hstack([bp.Cz, bp.Dzw, bp.Dzu])
            core = re - w_block - M_hat.T @ N - N.T @ M_hat - epsilon * eye_hat
            lhs = cp.bmat([[core, CDg.T], [CDg, -np.eye(p)]])
            if im is not None:
                zeros = np.zeros((k, p))
                im = cp.bmat([[im, zeros], [zeros.T, np.zeros((p, p))]])
            constraints.append(negative_definite(embed(lhs, im)))
            if Q is not None:
                constraints.append(q_positive(Q))
        Ps = cp.Variable((ns, ns), symmetric=True)
        Es = np.hstack([np.eye(ns), np.zeros((ns, m))])
        Ms = cp.hstack([self.K1s, -np.eye(m)])
        Nsx = cp.hstack([Ns, -X])
        eye_s = np.zeros((ns + m, ns + m))
        eye_s[:ns, :ns] = np.eye(ns)
        if discrete:
            Vs = cp.Variable((ns, ns + m))
            constraints.append(Vs == Ps @ self.ABs)
            margin = self.ABs.T @ Vs - decay * (Es.T @ Ps @ Es)
        else:
            margin = (self.ABs.T @ Ps @ Es + Es.T @ Ps @ self.ABs
                      + decay * (Es.T @ Ps @ Es))
        decay_lmi = margin - Ms.T @ Nsx - Nsx.T @ Ms - epsilon * eye_s
        constraints += [negative_definite(decay_lmi), positive_definite(Ps)]

    def set_plant(self, problem, gammas, loop):
        A, Bu = problem.plant.A, problem.Bu
        for AB, bp, channel, gamma in zip(self.AB, self.bounds, problem.channels(), gammas,
                                          strict=True):
            AB.value = np.hstack([A, channel.Bw, Bu])
            bp.set(channel, gamma)
        self.Cy.value = problem.Cy
        self.Cs.value = loop.C
        self.ABs.value = np.hstack([loop.A, loop.B])

    def set_multipliers(self, K1, K2, K1s):
        self.K1.value, self.K2.value, self.K1s.value = K1, K2, K1s


class IterationLmi:
    """Eq. (27) for ``n_plants`` plants: minimize ε with the multipliers fixed, X and Y shared."""

    def __init__(self, n, m, ny, ns, nw, bounds, discrete=False, n_plants=1):
        self.X = cp.Variable((m, m))
        self.Y = cp.Variable((m, ny))
        self.epsilon = cp.Variable()
        self.decay = cp.Parameter(nonneg=True)
        constraints = [self.epsilon >= EPSILON_FLOOR,
                       positive_definite(self.X + self.X.T, 2 * STRICT_MARGIN)]
        self.plants = [_PlantIteration(n, m, ny, ns, nw, bounds, discrete, self.X, self.Y,
                                       self.epsilon, self.decay, constraints, tag)
                       for tag in range(n_plants)]
        self.problem = cp.Problem(cp.Minimize(self.epsilon), constraints)

    def set_plant(self, problems, gammas, loops, sigma):
        """One problem and decay loop per plant (a single problem for one plant)."""
        problems = problems if isinstance(problems, (list, tuple)) else [problems]
        loops = loops if isinstance(loops, (list, tuple)) else [loops]
        for plant, problem, loop in zip(self.plants, problems, loops, strict=True):
            plant.set_plant(problem, gammas, loop)
        self.decay.value = decay_parameter(sigma, problems[0].sample_time)

    def set_multipliers(self, K1, K2=None, K1s=None):
        """``(K1, K2, K1s)`` for one plant, or a list of such triples (one per plant)."""
        triples = K1 if K2 is None else [(K1, K2, K1s)]
        for plant, triple in zip(self.plants, triples, strict=True):
            plant.set_multipliers(*triple)

    def gain(self) -> np.ndarray:
        return np.linalg.solve(self.X.value, self.Y.value)


def structure(problem, loop) -> tuple:
    """The key under which a problem's LMIs are compiled (sizes, range kinds, domain)."""
    n, m = problem.Bu.shape
    ny = problem.Cy.shape[0]
    channels = problem.channels()
    nw = sum(problem.plant.size(name) for name in problem.exogenous)
    bounds = tuple((c.bound.range.kind, c.Cz.shape[0], c.Bw.shape[1],
                    tuple(int(i) for i in c.w_columns)) for c in channels)
    return n, m, ny, loop.n_states, nw, bounds, problem.sample_time is not None


class SolveSession:
    """The SDP solves of one synthesis: the first solve of each compiled problem is cold.

    The compiled problems are cached across syntheses, and a warm re-solve
    (:data:`~hinfblocks.synthesis.lmi.sdp.WARM_START`) keeps the equilibration of
    the solve that built the solver object: its answer then depends on what was
    solved before, in another synthesis too (the same problem solved twice in one
    process gave gains 0.035 apart, issue 10). Starting each problem cold once per
    synthesis makes every synthesis depend on its own data alone, and gives what a
    fresh process gives (the published SEA numbers were computed that way).

    Parameters
    ----------
    stats : SolverStats or None
        Where the solves are recorded.
    """

    def __init__(self, stats: SolverStats | None = None):
        self.stats = stats
        self._started: set[int] = set()

    def solve(self, problem: cp.Problem) -> str:
        """:func:`~hinfblocks.synthesis.lmi.sdp.solve` without the SCS fall-back."""
        cold = id(problem) not in self._started
        self._started.add(id(problem))
        return solve(problem, self.stats, fallback=False, cold=cold)


_full_information_lmis = CompiledCache(lambda key: FullInformationLmi(*key), 32)
_iteration_lmis = CompiledCache(lambda key, n_plants: IterationLmi(*key, n_plants=n_plants), 32)


def full_information_lmi(key: tuple) -> FullInformationLmi:
    """The compiled step-1 LMI of a problem structure (rebuilt after a solver fault)."""
    return _full_information_lmis(key)


def iteration_lmi(key: tuple, n_plants: int = 1) -> IterationLmi:
    """The compiled step-2 LMI of a problem structure (rebuilt after a solver fault)."""
    return _iteration_lmis(key, n_plants)
