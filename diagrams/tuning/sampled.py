"""Sampled tunable blocks in the tuner: one rate, the ZOH model, the scaled bilinear map, checks.

A :class:`~hinfblocks.blocks.tunable.TunableGain` with ``period=T`` samples its inputs at
:math:`t_k = kT` and holds :math:`u_k = K y(t_k)` (a periodic discrete update of Drake); a
:class:`~hinfblocks.blocks.tunable.TunableController` with ``period=T`` runs
:math:`x_{k+1} = A_K x_k + B_K y(t_k)`, :math:`u_k = C_K x_k + D_K y(t_k)` the same way. Cut
by the linearization (:func:`~.linearize.linearize_between`), its held output is replaced by
the hook's control, so what remains is the continuous plant :math:`P(s)` the blocks see.
With the goals' weights appended (the weights act on the continuous signals, so they are
part of the plant that is sampled), :func:`tune` designs on

.. math::

    P_d = \\mathrm{ZOH}_T(P), \\qquad
    P_c(s) = P_d\\!\\left(\\frac{1 + sT/2}{1 - sT/2}\\right)

(:func:`~hinfblocks.synthesis.systems.bilinear.zoh_bilinear_plant`; the scaled map keeps
the physical time scale, so the engine's certificates do not degrade as :math:`T \\to 0`):
the continuous engine on :math:`P_c` with the same static gain is the discrete loop on
:math:`P_d` (a discrete controller :math:`K_d(z)` is seen as
:math:`K_c(s) = K_d((1 + sT/2)/(1 - sT/2))` of the same order:
:class:`~hinfblocks.synthesis.structured.sampled.BilinearController`).

**Every input is held**, the goals' exogenous inputs :math:`w` too: the design and the
checks' ``achieved`` are those of a loop whose disturbances and references are themselves
zero-order-hold signals of the same rate (the convention of ``hinfblocks sea design --rate``,
:mod:`~hinfblocks.synthesis.sof.sampled`). For a continuous :math:`w` the sample-instant
response differs (the weights then filter the true signal, not a staircase): each gain
check also reports it, :attr:`~.tuner.GoalCheck.continuous_input_peak`
(:func:`continuous_input_response`, on a grid), which on the SEA at 200 Hz is 0.0208 against
the held model's 0.0185. The goals are mapped by

- a band :math:`[\\omega_{lo}, \\omega_{hi}]` rad/s becomes the warped band
  :math:`\\frac{2}{T}[\\tan(\\omega_{lo}T/2), \\tan(\\omega_{hi}T/2)]` of :math:`P_c`; an
  unbounded band is the whole circle, up to Nyquist; a finite edge with
  :math:`\\omega T \\ge \\pi` is refused
  (:func:`~hinfblocks.synthesis.systems.bilinear.warped_band`);
- a decay rate :math:`\\alpha` (1/s) means the disk :math:`|z| \\le e^{-\\alpha T}`; the engine
  imposes the half-plane :math:`\\mathrm{Re}\\, s \\le -\\frac{2}{T}\\tanh(\\alpha T/2)` on
  :math:`P_c`'s loop, which is the disk of diameter :math:`[-1, e^{-\\alpha T}]` in :math:`z`
  (necessary, exact on the positive real axis, where the two boundaries are tangent: they
  agree to first order and differ at second order in :math:`\\arg z`:
  :func:`~hinfblocks.synthesis.systems.bilinear.disk_decay_abscissa`), and the verification
  checks the disk itself. When movable poles lie between the two at angles
  :math:`|\\arg z| < \\pi/2` (a lightly damped pair), :func:`~.tuner.tune` designs again with
  the half-plane whose z-disk passes through the one needing the largest abscissa
  (:func:`tightened_abscissa` over all movable poles outside the disk, at most
  :data:`DISK_RETRIES` times); a pole beyond (near :math:`z = -1`, an oscillation near
  Nyquist that a band goal leaves free) cannot be reached, and the VerificationError says
  which of the two ended the retries (a full-band gain goal, up to Nyquist, keeps such poles
  away);
- a damping ratio :math:`\\zeta` is on the discrete poles read as :math:`s = \\ln(z)/T`
  (principal branch: :func:`sampled_damping`); the engine imposes the cone
  :math:`-\\mathrm{Re}\\, s_c \\ge \\zeta' |s_c|` on the mapped loop's poles
  :math:`s_c = \\frac{2}{T}\\frac{z - 1}{z + 1}` (:func:`mapped_damping`), first with
  :math:`\\zeta' = \\zeta`: necessary (the goal's region lies inside it) and nearly
  sufficient for slow poles, the boundaries tangent at :math:`z = 1`; at the angle
  :math:`\\phi = \\omega_n T\\sqrt{1 - \\zeta^2}` the cone through the goal's boundary has
  :math:`\\zeta' = \\zeta(1 + (1 - \\zeta^2)(\\omega_n T)^2/6 + \\dots)`
  (:func:`tightened_damping`, exact at each angle). A movable pole that misses the goal
  makes :func:`~.tuner.tune` design again with the largest :math:`\\zeta'` of the missed
  poles' angles (the same :data:`DISK_RETRIES`); a pole on the negative real axis
  (:math:`\\phi = \\pi`: its image is real, inside every cone) cannot be reached, and the
  VerificationError says so;
- a passivity goal is on the discrete port :math:`T_d(z)` from the held source to the
  sampled target: :math:`T_d + T_d^H \\succeq -2\\delta I` on the unit circle, through its
  scattering :math:`S_d = (T_d + \\delta - \\rho)(T_d + \\delta + \\rho)^{-1}`. The map sends
  the circle onto the imaginary axis and is a pointwise change of variable, so the mapped
  port :math:`T_c(s) = T_d(z(s))` is positive real exactly when :math:`T_d` is passive on
  the circle and :math:`\\|S_c\\|_\\infty = \\|S_d\\|_\\infty`: the bound carries over
  exactly. The port terminated by :math:`\\rho` is a loop of its own whose mapped
  feedthrough from ``u`` to ``y`` is not the goals' (:math:`P_d(-1)` changes with the load),
  so it joins the stack as one more copy of the repeated gain with its own feedthrough (the
  hard bound :math:`\\|S_c\\| \\le 1` on that copy); the stack's decay and damping then also
  apply to the terminated loop (a sufficient condition, the real loop is what is checked);
- a margin goal's sensitivity bound is the gain goal from the point to itself with the
  injection held, and its margins are those of the discrete loop opened at the point
  (:func:`opened_at_point` with the opened signal held, every other input as before),
  computed on the unit circle. Both are exact for a point on a sampled block's input (only
  its samples are read) or output (the signal there is held already) without a feedthrough
  :math:`D_{yu}` (with one, margin goals are refused: the loop opened on that delayed path
  is not modelled yet); elsewhere they are the
  held-injection model of a hybrid loop, whose true gain and phase margins (the continuous
  signal scaled or delayed between samples) the discrete loop does not define;
- the feedthrough :math:`P_c` gains from ``u`` to ``y`` (:math:`P_d(-1)`) is tuned through
  :class:`~hinfblocks.synthesis.structured.sampled.AlgebraicFeedthrough`.

The verification (:func:`sampled_closed_loop`) is the discrete closed loop of the
*re-linearized* tuned diagram's continuous part behind the hold, closed with the discrete
controller derived from the tuned blocks' own periodic update (:func:`block_discrete_law`:
the AutoDiff Jacobian of each block's update and held output in its tuned context, not the
structure's reading of θ); its goals are discrete-time peaks on the unit circle (spectral
radius below :math:`1 - 10^{-9}` first), the continuous-input peak beside them, and its
poles against the disk.

Several operating points: each mapped plant has its own feedthrough :math:`P_{d,i}(-1)`,
and the engine sees one structure through one feedthrough, so the mapped plants are stacked
into one block-diagonal plant (:func:`stacked_plant`) closed by the gain repeated on the
diagonal with the same parameters (:class:`~hinfblocks.synthesis.structured.sampled.Repeated`):
a goal's channel of the stacked loop is block-diagonal, its peak the worst operating point's.

A sampled :class:`~hinfblocks.synthesis.structured.Pid` runs the Tustin PID
:math:`K_d(z) = K_c\\big(\\frac{2}{T}\\frac{z - 1}{z + 1}\\big)`, whose image under the
scaled map is the continuous PID :math:`K_c(s) = k_p + k_i/s + k_d s/(\\tau s + 1)` itself:
the engine tunes the continuous Pid on the mapped plant, and the block runs the same gains
(:func:`~hinfblocks.blocks.tunable.discrete_controller`). A tuned τ is kept above
:math:`T/2` (:class:`~hinfblocks.synthesis.structured.sampled.FlooredPid`, where the filter's
pole :math:`z_F = (2\\tau - T)/(2\\tau + T)` would turn negative), and θ where the mapped loop
is ill-posed through :math:`P_d(-1)` are infeasible points the engine's line search backs
off from. A PID with a ``limit`` is linearized inside it, where its sampled back-calculation
anti-windup is inactive (the block's docstring): the design is the plain law's.

A feedthrough of the cut plant from a sampled block's output to a sampled input, between
two blocks (a sampled cascade: an outer loop's held output is the inner loop's reference)
or from a block to itself (the plant's direct feedthrough :math:`D_{yu}`), is a one-sample
delay: Drake's periodic updates at :math:`t_k` all read the context before any of them is
applied, where the held outputs are still :math:`u_{k-1}`, so

.. math::

    y_k = C_y x_k + D_{yw} w_k + D_{yu} u_{k-1}, \\qquad
    z_k = C_z x_k + D_{zw} w_k + D_{zu} u_k .

The held model gets delay states :math:`\\xi_k = u_{k-1}` on the columns of :math:`D_{yu}`
that are not zero (:func:`~hinfblocks.synthesis.systems.bilinear.zoh_delayed_plant`: a
discrete plant without ``u -> y`` feedthrough, the plain ZOH model when :math:`D_{yu} = 0`),
in the design (:func:`~hinfblocks.synthesis.systems.bilinear.zoh_bilinear_plant` with
``delayed``) and in every check (:func:`sampled_closed_loop`,
:func:`continuous_input_response`, the movable poles); a Drake simulation of the hybrid
loop follows it at the samples to rounding.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ...synthesis.systems.bilinear import checked_period, zoh_delayed_plant
from ...synthesis.systems.lti import StateSpace
from ...synthesis.systems.plant import GeneralizedPlant, lft_lower

__all__ = ["CONTINUOUS_INPUT_GRID", "DISK_RETRIES", "OPENING_RTOL", "block_discrete_law",
           "continuous_input_peak", "continuous_input_response",
           "copy_name", "mapped_damping", "opened_at_point", "sample_period",
           "sampled_closed_loop", "sampled_damping", "sampled_decay_rate", "stacked_plant",
           "tightened_abscissa", "tightened_damping"]

#: Designs after the first when the verified disk misses a decay goal: each moves the imposed
#: half-plane to the missed pole's angle (:func:`tightened_abscissa`); on the SEA at 200 Hz one
#: retry meets the disk.
DISK_RETRIES = 3
#: Frequencies of the grid on which :func:`continuous_input_peak` evaluates a band (half
#: evenly spaced, half geometrically from the band's low end, plus the held model's peak
#: frequency): a lower bound of the true peak, not a certificate; on the SEA at 200 Hz the
#: grid's value agrees with a 20 000-point grid to 1e-6.
CONTINUOUS_INPUT_GRID = 2000


def sample_period(blocks) -> float | None:
    """The one sample period (s) of the tuned blocks ``blocks`` (``{path: block}``), or
    ``None`` when all are continuous; a ValueError listing each block's period when they mix
    rates (or sampled and continuous blocks)."""
    periods = {path: getattr(block, "period", None) for path, block in blocks.items()}
    found = set(periods.values())
    if found == {None}:
        return None
    if len(found) > 1:
        listed = ", ".join(f"{path!r}: {'continuous' if T is None else f'{T:g} s'}"
                           for path, T in periods.items())
        raise ValueError(f"the tuned blocks must share one sample period (or all be "
                         f"continuous); got {listed}")
    return found.pop()


def sampled_closed_loop(plant: GeneralizedPlant, controller, period: float, measured: str,
                        control: str) -> GeneralizedPlant:
    """The discrete closed loop of a continuous ``plant`` behind a zero-order hold of
    ``period`` s with ``control = K measured`` at the samples: for a static gain and a plant
    without feedthrough from ``control`` to ``measured``

    .. math::

        x_{k+1} = (A_d + B_{d,u} K C_y)\\, x_k + (B_{d,w} + B_{d,u} K D_{yw})\\, w_k,

    outputs :math:`z_k = (C_z + D_{zu} K C_y) x_k + (D_{zw} + D_{zu} K D_{yw}) w_k` (``dt`` =
    ``period``): the sampled loop at the instants :math:`t_k` for inputs held over each
    period. A feedthrough :math:`D_{yu}` (the plant's own, or a sampled cascade's) is read
    one sample late, as the blocks' simultaneous updates read it
    (:func:`~hinfblocks.synthesis.systems.bilinear.zoh_delayed_plant`): with
    :math:`\\xi_k = u_{k-1}` (kept only on the columns of :math:`D_{yu}` that are not zero),
    :math:`u_k = K (C_y x_k + D_{yu} \\xi_k + D_{yw} w_k)` and

    .. math::

        x_{k+1} &= (A_d + B_{d,u} K C_y)\\, x_k + B_{d,u} K D_{yu}\\, \\xi_k
        + (B_{d,w} + B_{d,u} K D_{yw})\\, w_k, \\qquad \\xi_{k+1} = u_k, \\\\
        z_k &= (C_z + D_{zu} K C_y)\\, x_k + D_{zu} K D_{yu}\\, \\xi_k
        + (D_{zw} + D_{zu} K D_{yw})\\, w_k,

    always well posed. ``controller``: a matrix, or a discrete StateSpace (``dt = period``);
    the state is :math:`[x; \\xi; x_K]` (:math:`\\xi` only where :math:`D_{yu} \\ne 0`,
    :math:`x_K` the controller's own)."""
    if not isinstance(controller, StateSpace):
        controller = np.atleast_2d(np.asarray(controller, float))
    return lft_lower(zoh_delayed_plant(plant, period, measured, control), controller,
                     measured, control)


def continuous_input_response(plant: GeneralizedPlant, controller, period: float,
                              measured: str, control: str, source: str, output: str,
                              omegas) -> np.ndarray:
    r"""The sample-instant response of the sampled loop (:func:`sampled_closed_loop`) from a
    *continuous* input ``source`` :math:`w(t) = e^{j\omega t}` to ``output``: an array
    ``(len(omegas), n_output, n_source)``, :math:`z_k = G(\omega)\, e^{j\omega kT}` in
    steady state.

    Over one period with :math:`u` held and :math:`w(kT + \tau) = e^{j\omega kT}
    e^{j\omega\tau}`,

    .. math::

        x_{k+1} = A_d x_k + B_{d,u} u_k + \tilde B_w(\omega)\, e^{j\omega kT}, \qquad
        \tilde B_w(\omega) = \int_0^T e^{A(T - \tau)} B_w e^{j\omega\tau}\, d\tau
        = (j\omega I - A)^{-1}(e^{j\omega T} I - A_d)\, B_w

    (the closed form where :math:`j\omega` is not an eigenvalue of :math:`A`; computed as
    the upper right block of :math:`\exp([A, B_w; 0, j\omega I]\, T)`, which has no such
    exception), in place of the held model's :math:`B_{d,w} = \tilde B_w(0)`; the
    measurement and the output read :math:`w(kT) = e^{j\omega kT}` through :math:`D` as
    before, and a feedthrough :math:`D_{yu}` one sample late (its delay states :math:`\xi`
    are not driven by :math:`w`: :func:`sampled_closed_loop`). So :math:`G(\omega) =
    G_{held}(e^{j\omega T}) + C_{cl} (e^{j\omega T} I - A_{cl})^{-1} [\tilde B_w(\omega) -
    B_{d,w}; 0]` with the held closed loop's :math:`(A_{cl}, C_{cl})` (state
    :math:`[x; \xi; x_K]`).
    """
    omegas = np.atleast_1d(np.asarray(omegas, float))
    held = zoh_delayed_plant(plant, period, measured, control)
    closed = lft_lower(held, controller, measured, control)
    n, n_cl = plant.n_states, closed.n_states
    B_w = plant.B(source)
    m = B_w.shape[1]
    blocks = np.zeros((omegas.size, n + m, n + m), complex)
    blocks[:, :n, :n] = plant.A
    blocks[:, :n, n:] = B_w
    blocks[:, n:, n:] = 1j * omegas[:, None, None] * np.eye(m)
    integral = scipy.linalg.expm(blocks * period)[:, :n, n:]
    # the closed loop's input columns for w with B̃_w(ω) in place of the held B_d,w: one
    # stacked solve for every frequency (a Python loop of small solves is slow where BLAS
    # threads contend)
    columns = np.broadcast_to(closed.B(source).astype(complex), (omegas.size, n_cl, m)).copy()
    columns[:, :n] += integral - held.B(source)[:n]
    z = np.exp(1j * omegas * period)
    resolvent = np.linalg.solve(z[:, None, None] * np.eye(n_cl) - closed.A, columns)
    return closed.C(output) @ resolvent + closed.D(output, source)


def continuous_input_peak(plant: GeneralizedPlant, controller, period: float, measured: str,
                          control: str, source: str, output: str, band,
                          also=()) -> tuple[float, float]:
    """``(peak, frequency)``: the largest :math:`\\sigma_{\\max}` of
    :func:`continuous_input_response` on a grid of :data:`CONTINUOUS_INPUT_GRID` frequencies
    (rad/s) over ``band`` (its upper end at most the Nyquist frequency :math:`\\pi/T`),
    plus the frequencies ``also`` inside it (the held model's peak): a grid value, a lower
    bound of the continuous-input peak."""
    lo, hi = float(band[0]), min(float(band[1]), np.pi / period)
    half = CONTINUOUS_INPUT_GRID // 2
    start = lo if lo > 0 else min(hi * 1e-4, 1e-3)
    grid = np.concatenate([np.linspace(lo, hi, half), np.geomspace(start, hi, half),
                           [w for w in also if np.isfinite(w) and lo <= w <= hi]])
    response = continuous_input_response(plant, controller, period, measured, control,
                                         source, output, grid)
    sigma = np.linalg.svd(response, compute_uv=False)[:, 0]
    k = int(np.argmax(sigma))
    return float(sigma[k]), float(grid[k])


def block_discrete_law(block, root_context) -> StateSpace:
    r"""The discrete controller :math:`(A_K, B_K, C_K, D_K)` a sampled tunable block
    implements in ``root_context`` (a root context of a diagram holding it, or its own),
    from its own periodic update and output (``dt`` = its period):

    .. math::

        A_K = \frac{\partial x_K^+}{\partial x_K}, \quad
        B_K = \frac{\partial x_K^+}{\partial y}, \quad
        C_K = \frac{\partial u}{\partial u_h} \frac{\partial u_h^+}{\partial x_K}, \quad
        D_K = \frac{\partial u}{\partial u_h} \frac{\partial u_h^+}{\partial y}

    (:math:`x_K^+`, :math:`u_h^+` the update of its state and held value, :math:`u` its
    output ports), AutoDiffXd Jacobians of the block's scalar-converted copy with the
    context's time, states and parameters (θ, hooks): what the block does, independently of
    the structure's reading of θ. A ValueError if its output depends on its input or state
    other than through the held value (it would not be a sampled law).
    """
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    own = block.GetMyContextFromRoot(root_context)
    copy = block.ToAutoDiffXd()
    context = copy.CreateDefaultContext()
    context.SetTimeStateAndParametersFrom(own)
    n_x, n_u, n_y = block.order, block.n_u, block.n_y
    held_index = block._held_index
    x0 = own.get_discrete_state(block._state_index).CopyToVector() if n_x else np.zeros(0)
    values = np.concatenate([x0, own.get_discrete_state(held_index).CopyToVector(),
                             np.zeros(n_y)])
    variables = InitializeAutoDiff(values).ravel()
    if n_x:
        context.get_mutable_discrete_state(block._state_index).SetFromVector(variables[:n_x])
    context.get_mutable_discrete_state(held_index).SetFromVector(variables[n_x:n_x + n_u])
    start = n_x + n_u
    for port in _copy_ports(copy, block):
        port.FixValue(context, variables[start:start + port.size()])
        start += port.size()
    update = copy.EvalUniquePeriodicDiscreteUpdate(context)
    held = ExtractGradient(update.get_vector(held_index).CopyToVector())
    state = ExtractGradient(update.get_vector(block._state_index).CopyToVector()) if n_x \
        else np.zeros((0, values.size))
    output = ExtractGradient(np.concatenate([copy.GetOutputPort(name).Eval(context)
                                             for name, _ in block.outputs]))
    through = output[:, n_x:n_x + n_u]
    if np.any(output[:, :n_x]) or np.any(output[:, n_x + n_u:]):
        raise ValueError(f"the sampled block {block.get_name()!r}'s output depends on its "
                         "input or state other than through its held value")
    inputs = slice(n_x + n_u, values.size)
    return StateSpace(state[:, :n_x], state[:, inputs], through @ held[:, :n_x],
                      through @ held[:, inputs], dt=block.period)


def _copy_ports(copy, block) -> list:
    """The input ports of ``copy`` (a scalar-converted ``block``) in ``block``'s order."""
    return [copy.GetInputPort(name) for name, _ in block.inputs]


def sampled_decay_rate(poles, period: float) -> float:
    """:math:`-\\ln(\\max_i |z_i|)/T` (1/s): the continuous decay rate a discrete loop with
    ``poles`` achieves (``inf`` without poles or with all at :math:`z = 0`, deadbeat)."""
    moduli = np.abs(np.asarray(poles, complex))
    if not moduli.size:
        return np.inf
    largest = float(moduli.max())
    return np.inf if largest == 0.0 else -float(np.log(largest)) / float(period)


def copy_name(name: str, index: int, copies: int) -> str:
    """The name of signal group ``name`` of copy ``index`` in a stack of ``copies`` plants
    (``name`` itself for a single one)."""
    return name if copies == 1 else f"{name}@{index}"


def stacked_plant(plants, shared) -> GeneralizedPlant:
    """The plants side by side, one block-diagonal realization: every signal group of copy
    ``i`` renamed :func:`copy_name` except the groups named in ``shared`` (the control and the
    measurement), which are the copies' groups concatenated in order.

    .. math::

        A = \\operatorname{diag}(A_i), \\quad B = \\operatorname{diag}(B_i), \\quad
        C = \\operatorname{diag}(C_i), \\quad D = \\operatorname{diag}(D_i),

    columns and rows then permuted so that the shared groups come last. A gain closing the
    shared pair block-diagonally
    (:class:`~hinfblocks.synthesis.structured.sampled.Repeated`) closes each copy on its own.
    """
    plants = list(plants)
    N = len(plants)
    if N == 1:
        return plants[0]
    system = StateSpace(scipy.linalg.block_diag(*[p.A for p in plants]),
                        scipy.linalg.block_diag(*[p.system.B for p in plants]),
                        scipy.linalg.block_diag(*[p.system.C for p in plants]),
                        scipy.linalg.block_diag(*[p.system.D for p in plants]))
    columns, inputs = _stacked_order([p.inputs for p in plants], shared)
    rows, outputs = _stacked_order([p.outputs for p in plants], shared)
    return GeneralizedPlant(StateSpace(system.A, system.B[:, columns], system.C[rows],
                                       system.D[np.ix_(rows, columns)]), inputs, outputs)


def _stacked_order(groups, shared) -> tuple[np.ndarray, list]:
    """The stacked indices and the named groups of :func:`stacked_plant`: the copies'
    own groups in order, then each shared group (of those on this side) across the copies."""
    N, start, own, common = len(groups), 0, [], {name: [] for name in shared}
    own_groups = []
    for i, copy in enumerate(groups):
        for name, size in copy:
            indices = list(range(start, start + size))
            start += size
            if name in common:
                common[name] += indices
            else:
                own += indices
                own_groups.append((copy_name(name, i, N), size))
    present = [name for name in shared if any(name == g for copy in groups for g, _ in copy)]
    order = own + [k for name in present for k in common[name]]
    return np.array(order, int), own_groups + [(name, len(common[name])) for name in present]


def tightened_abscissa(pole: complex, rate: float, period: float) -> float | None:
    """The half-plane abscissa :math:`\\sigma'` (1/s, of the scaled map) whose disk in
    :math:`z` passes through :math:`r e^{j\\phi}`, :math:`r = e^{-\\alpha T}`,
    :math:`\\phi = |\\arg|` ``pole``: the half-plane :math:`\\mathrm{Re}\\,s \\le -\\sigma'` is
    the disk of diameter :math:`[-1, r']` with

    .. math::

        r' = r\\,\\frac{r + \\cos\\phi}{1 + r\\cos\\phi}, \\qquad
        \\sigma' = \\frac{2}{T}\\,\\frac{1 - r'}{1 + r'}

    (the circle of centre :math:`(r' - 1)/2` and radius :math:`(1 + r')/2` through
    :math:`r e^{j\\phi}`; :math:`r' = r` at :math:`\\phi = 0`), so that a pole at that angle
    meets the goal's disk. ``None`` for :math:`\\cos\\phi \\le 0` (a pole near
    :math:`z = -1`: the disk through it would exclude the slow poles).

    Examples
    --------
    >>> r = np.exp(-0.5 * 0.1)
    >>> sigma = tightened_abscissa(r * np.exp(0.3j), 0.5, 0.1)
    >>> r_prime = (1 - sigma * 0.05) / (1 + sigma * 0.05)   # s = -sigma: z = (1 + sT/2)/(1 - sT/2)
    >>> bool(np.isclose(abs(r * np.exp(0.3j) - (r_prime - 1) / 2), (1 + r_prime) / 2))
    True
    """
    period = checked_period(period)
    phi = abs(float(np.angle(pole)))
    if np.cos(phi) <= 0.0:
        return None
    r = float(np.exp(-float(rate) * period))
    shrunk = r * (r + np.cos(phi)) / (1.0 + r * np.cos(phi))
    return 2.0 / period * float((1.0 - shrunk) / (1.0 + shrunk))


def sampled_damping(poles) -> np.ndarray:
    r"""The damping ratios of discrete poles :math:`z` read as continuous ones,
    :math:`s = \ln(z)/T` (principal branch, :math:`|\mathrm{Im}\, sT| \le \pi`): with
    :math:`z = r e^{j\phi}`,

    .. math::

        \zeta(z) = \frac{-\mathrm{Re}\, s}{|s|} = \frac{-\ln r}{\sqrt{\ln^2 r + \phi^2}},

    which does not depend on :math:`T` (dimensionless; 1 at the deadbeat :math:`z = 0` and
    on :math:`(0, 1)`, 0 on the unit circle, negative outside it).

    Examples
    --------
    >>> s = -0.5 + 0.5j * np.sqrt(3.0)          # ζ = 0.5, ω_n = 1 rad/s, sampled every 0.2 s
    >>> np.round(sampled_damping([np.exp(0.2 * s), 0.0]), 12).tolist()
    [0.5, 1.0]
    """
    z = np.atleast_1d(np.asarray(poles, complex))
    zeta = np.ones(z.shape)
    nonzero = z != 0
    s = np.log(z[nonzero])
    modulus = np.abs(s)
    zeta[nonzero] = np.divide(-s.real, modulus, out=np.zeros(s.shape), where=modulus > 0)
    return zeta


def mapped_damping(poles) -> np.ndarray:
    r"""The damping ratios of the images :math:`s_c = \frac{2}{T}\frac{z - 1}{z + 1}` of
    discrete poles on the scaled bilinear map (the loop the engine designs on): with
    :math:`z = r e^{j\phi}`,

    .. math::

        \zeta_c(z) = \frac{-\mathrm{Re}\, s_c}{|s_c|}
        = \frac{1 - r^2}{\sqrt{(1 - r^2)^2 + 4 r^2 \sin^2\phi}}

    (independent of :math:`T`; 1 on the negative real axis :math:`-1 < z \le 0`, whose
    images are real).

    Examples
    --------
    >>> r, phi = 0.9, 0.3
    >>> bool(np.isclose(mapped_damping([r * np.exp(1j * phi)])[0],
    ...                 (1 - r**2) / np.sqrt((1 - r**2)**2 + 4 * r**2 * np.sin(phi)**2)))
    True
    """
    z = np.atleast_1d(np.asarray(poles, complex))
    w = (z - 1.0) / (z + 1.0)
    modulus = np.abs(w)
    return np.divide(-w.real, modulus, out=np.zeros(w.shape), where=modulus > 0)


def tightened_damping(pole: complex, ratio: float) -> float | None:
    r"""The damping ratio :math:`\zeta'` of the cone on the scaled bilinear map whose image in
    :math:`z` meets the goal's boundary (ratio :math:`\zeta` on :math:`\ln(z)/T`) at the
    angle :math:`\phi = |\arg|` ``pole``: the goal's boundary there is
    :math:`z^* = r^* e^{j\phi}` with :math:`r^* = e^{-\phi\zeta/\sqrt{1 - \zeta^2}}` (the pole
    :math:`s = \omega_n(-\zeta + j\sqrt{1 - \zeta^2})` sampled, :math:`\phi = \omega_n T
    \sqrt{1 - \zeta^2}`), and :math:`\zeta' = \zeta_c(z^*)` (:func:`mapped_damping`).

    On a ray :math:`\arg z = \phi` both :math:`\zeta(z)` (:func:`sampled_damping`) and
    :math:`\zeta_c(z)` decrease as :math:`r` grows, so there :math:`\zeta(z) \ge \zeta
    \iff r \le r^* \iff \zeta_c(z) \ge \zeta'`: a cone through the missed pole's angle is
    exact at that angle. :math:`\zeta'` grows with :math:`\phi` from :math:`\zeta`
    (:math:`\phi \to 0`, where the two boundaries are tangent at :math:`z = 1`;
    :math:`\zeta' = \zeta\,(1 + (1 - \zeta^2)(\omega_n T)^2/6 + O((\omega_n T)^4))`) to 1
    (:math:`\phi \to \pi`). ``None`` where :math:`\zeta' \ge 1` (a pole on the negative real
    axis, :math:`\phi = \pi`: its image is real, inside every cone, and no ratio below 1
    excludes it).

    Examples
    --------
    >>> pole = 0.8 * np.exp(0.4j)
    >>> sharper = tightened_damping(pole, 0.5)
    >>> r_star = np.exp(-0.4 * 0.5 / np.sqrt(0.75))      # the goal's boundary at arg z = 0.4
    >>> bool(np.isclose(mapped_damping([r_star * np.exp(0.4j)])[0], sharper)), sharper > 0.5
    (True, True)
    """
    zeta = float(ratio)
    phi = abs(float(np.angle(pole)))
    boundary = np.exp(-phi * zeta / np.sqrt(1.0 - zeta ** 2) + 1j * phi)
    sharper = float(mapped_damping([boundary])[0])
    return sharper if sharper < 1.0 else None


#: :math:`\sigma_{\min}` of an analysis point's feedthrough :math:`\partial s/\partial v`
#: (:func:`opened_at_point`) below this fraction of :math:`\max(1, \sigma_{\max})` is an
#: algebraic loop through the point that is not well posed: its inverse would amplify the
#: linearization's rounding (about 1e-15 relative) beyond 1e-5 in the opened loop.
OPENING_RTOL = 1e-10


def opened_at_point(plant: GeneralizedPlant, injection: str, measurement: str
                    ) -> GeneralizedPlant:
    r"""The plant with the loop opened at an analysis point, from ``plant`` closed there.

    An :class:`~hinfblocks.blocks.tunable.AnalysisPoint` passes :math:`s = r + v` (``r`` its
    input, ``v`` the injection ``injection``) and everything downstream reads :math:`s`, the
    measurement ``measurement``; so with the plant's rows :math:`s = C_s x + D_{sv} v +
    D_{sq} q` (``q`` its other inputs), the loop opened at the point, driven by
    :math:`\xi = s` in place of :math:`v`, has

    .. math::

        v = E(\xi - C_s x - D_{sq} q), \quad E = D_{sv}^{-1}, \qquad
        r = \xi - v

    substituted into every row: the same signal groups, ``injection`` now :math:`\xi` (the
    point's output, driven) and ``measurement`` now :math:`r` (the signal returning to the
    point). :math:`D_{sv} = (I - G_{rs}(\infty))^{-1}` is invertible whenever the loop
    through the point is well posed (a ValueError naming the point otherwise,
    :data:`OPENING_RTOL`). Closed by :math:`\xi = r + v` it is ``plant`` again.

    Examples
    --------
    A lag :math:`1/(s + 1)` behind the point, fed back with gain :math:`-k`: closed at the
    point, :math:`s = v - k\,x`; opened, the returning signal is :math:`r = -k\,x` with
    :math:`\dot x = -x + \xi`:

    >>> k = 2.0
    >>> closed = GeneralizedPlant(StateSpace([[-1.0 - k]], [[1.0]], [[-k]], [[1.0]]),
    ...                           [("v", 1)], [("s", 1)])
    >>> opened = opened_at_point(closed, "v", "s").system
    >>> opened.A.tolist(), opened.B.tolist(), opened.C.tolist(), opened.D.tolist()
    ([[-1.0]], [[1.0]], [[-2.0]], [[0.0]])
    """
    system = plant.system
    v, s = plant.input_slice(injection), plant.output_slice(measurement)
    D_sv = system.D[s, v]
    singular = np.linalg.svd(D_sv, compute_uv=False)
    if singular[-1] < OPENING_RTOL * max(1.0, singular[0]):
        raise ValueError(f"the loop through the point {measurement!r} is not well posed "
                         f"(sigma_min of its feedthrough = {singular[-1]:.3g}): it cannot be "
                         "opened there")
    E = np.linalg.inv(D_sv)
    n_q = system.n_inputs
    embed = np.zeros((n_q, D_sv.shape[0]))  # v's columns among all inputs
    embed[v] = np.eye(D_sv.shape[0])
    others = np.eye(n_q)
    others[v, v] = 0.0
    # v = F x + G q', q' the new inputs (ξ in v's place); q = H q' + embed F x
    F = -E @ system.C[s]
    G = -E @ system.D[s] @ others + E @ embed.T
    H = others + embed @ G
    A = system.A + system.B @ embed @ F
    C = system.C + system.D @ embed @ F
    D = system.D @ H
    C[s], D[s] = -F, embed.T - G  # r = ξ - v
    return GeneralizedPlant(StateSpace(A, system.B @ H, C, D, system.dt), plant.inputs,
                            plant.outputs, plant.state_names)
