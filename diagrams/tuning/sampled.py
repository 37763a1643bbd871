"""Sampled tunable blocks in the tuner: one rate, the ZOH model, the bilinear map, checks.

A :class:`~hinfblocks.blocks.tunable.TunableGain` with ``period=T`` samples its inputs at
:math:`t_k = kT` and holds :math:`u_k = K y(t_k)` (a periodic discrete update of Drake); a
:class:`~hinfblocks.blocks.tunable.TunableController` with ``period=T`` runs
:math:`x_{k+1} = A_K x_k + B_K y(t_k)`, :math:`u_k = C_K x_k + D_K y(t_k)` the same way. Cut
by the linearization (:func:`~.linearize.linearize_between`), its held output is replaced by
the hook's control, so what remains is the continuous plant :math:`P(s)` the blocks see.
With the goals' weights appended (the weights act on the continuous signals, so they are
part of the plant that is sampled), :func:`tune` designs on

.. math::

    P_d = \\mathrm{ZOH}_T(P), \\qquad P_c(s) = P_d\\!\\left(\\frac{1 + s}{1 - s}\\right)

(:func:`~hinfblocks.synthesis.systems.bilinear.zoh_bilinear_plant`): the continuous engine
on :math:`P_c` with the same static gain is the discrete loop on :math:`P_d` (a discrete
controller :math:`K_d(z)` is seen as :math:`K_c(s) = K_d((1+s)/(1-s))` of the same order:
:class:`~hinfblocks.synthesis.structured.sampled.BilinearController`), its goals mapped by

- a band :math:`[\\omega_{lo}, \\omega_{hi}]` rad/s becomes the warped band
  :math:`[\\tan(\\omega_{lo}T/2), \\tan(\\omega_{hi}T/2)]` of :math:`P_c` (the discrete angle
  :math:`\\theta = \\omega T` rad/sample, :math:`\\nu = \\tan(\\theta/2)`); an unbounded band
  is the whole circle, up to Nyquist; a finite edge with :math:`\\omega T \\ge \\pi` is
  refused (:func:`~hinfblocks.synthesis.systems.bilinear.warped_band`);
- a decay rate :math:`\\alpha` (1/s) means the disk :math:`|z| \\le e^{-\\alpha T}`; the engine
  imposes the half-plane :math:`\\mathrm{Re}\\, s \\le -\\tanh(\\alpha T/2)` on :math:`P_c`'s
  loop, which is the disk of diameter :math:`[-1, e^{-\\alpha T}]` in :math:`z` (necessary,
  exact on the positive real axis and to second order for slow poles:
  :func:`~hinfblocks.synthesis.systems.bilinear.disk_decay_abscissa`), and the verification
  checks the disk itself. A pole between the two at an angle :math:`|\\arg z| < \\pi/2`
  (a lightly damped pair) makes :func:`~.tuner.tune` design again with the half-plane whose
  z-disk passes through :math:`e^{-\\alpha T} e^{j \\arg z}` (:func:`tightened_abscissa`, at
  most :data:`DISK_RETRIES` times); one beyond (near :math:`z = -1`, an oscillation near
  Nyquist that a band goal leaves free) is a VerificationError naming it (a full-band gain
  goal, up to Nyquist, keeps such poles away);
- the feedthrough :math:`P_c` gains from ``u`` to ``y`` (:math:`P_d(-1)`) is tuned through
  :class:`~hinfblocks.synthesis.structured.sampled.AlgebraicFeedthrough`.

The verification (:func:`sampled_closed_loop`) is the discrete closed loop of the
*re-linearized* tuned diagram's continuous part behind the hold, closed with the gains read
from the tuned contexts; its goals are discrete-time peaks on the unit circle (spectral radius
below :math:`1 - 10^{-9}` first) and its poles against the disk.

Several operating points: each mapped plant has its own feedthrough :math:`P_{d,i}(-1)`,
and the engine sees one structure through one feedthrough, so the mapped plants are stacked
into one block-diagonal plant (:func:`stacked_plant`) closed by the gain repeated on the
diagonal with the same parameters (:class:`~hinfblocks.synthesis.structured.sampled.Repeated`):
a goal's channel of the stacked loop is block-diagonal, its peak the worst operating point's.

Not yet sampled: a PID (:class:`~hinfblocks.synthesis.structured.Pid`'s Ω is a continuous
realization; the block refuses ``period`` with it), damping, passivity and margin goals, and
a feedthrough between the sampled blocks (a sampled cascade: Drake's blocks update together,
so the inner one samples the outer one's previous output, a delay the ZOH model does not
have).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ...synthesis.sof.sampled import zoh_plant
from ...synthesis.systems.lti import StateSpace
from ...synthesis.systems.plant import GeneralizedPlant, lft_lower

__all__ = ["DISK_RETRIES", "check_sampled_tuning", "copy_name", "sample_period",
           "sampled_closed_loop", "sampled_decay_rate", "stacked_plant", "tightened_abscissa"]

#: Designs after the first when the verified disk misses a decay goal: each moves the imposed
#: half-plane to the missed pole's angle (:func:`tightened_abscissa`); on the SEA at 200 Hz one
#: retry meets the disk.
DISK_RETRIES = 3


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


def check_sampled_tuning(period: float, goals, plants) -> None:
    """What :func:`~.tuner.tune` can do with sampled blocks (module docstring), or a
    ValueError naming what is not yet supported. ``goals``: all goals; ``plants``: the cut
    plants (their ``u -> y`` feedthrough must be zero)."""
    from .goals import DecayGoal, GainGoal, MarginGoal

    unsupported = [g.name for g in goals if isinstance(g, MarginGoal) or
                   not isinstance(g, GainGoal | DecayGoal)]
    if unsupported:
        raise ValueError(f"with blocks sampled every {period:g} s the tuner takes gain goals "
                         f"(a band, a weight; tracking and effort goals) and decay goals; not "
                         f"yet {unsupported} (damping, passivity and margin goals are "
                         "continuous-time checks)")
    from .linearize import CONTROL, MEASUREMENT

    for plant in plants:
        if np.any(plant.D(MEASUREMENT, CONTROL)):
            raise ValueError("the sampled blocks' outputs reach their inputs without dynamics "
                             "(a sampled cascade): not yet supported, the blocks update "
                             "together and the inner one samples the outer one's previous "
                             "output")


def sampled_closed_loop(plant: GeneralizedPlant, controller, period: float, measured: str,
                        control: str) -> GeneralizedPlant:
    """The discrete closed loop of a continuous ``plant`` behind a zero-order hold of
    ``period`` s with ``control = K measured`` at the samples: for a static gain

    .. math::

        x_{k+1} = (A_d + B_{d,u} K C_y)\\, x_k + (B_{d,w} + B_{d,u} K D_{yw})\\, w_k,

    outputs :math:`z_k = (C_z + D_{zu} K C_y) x_k + (D_{zw} + D_{zu} K D_{yw}) w_k` (``dt`` =
    ``period``): the sampled loop at the instants :math:`t_k` for inputs held over each
    period. ``controller``: a matrix, or a discrete StateSpace (``dt = period``; state
    :math:`[x; x_K]` then)."""
    if not isinstance(controller, StateSpace):
        controller = np.atleast_2d(np.asarray(controller, float))
    return lft_lower(zoh_plant(plant, period), controller, measured, control)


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
    """The half-plane abscissa :math:`\\sigma'` whose disk in :math:`z` passes through
    :math:`r e^{j\\phi}`, :math:`r = e^{-\\alpha T}`, :math:`\\phi = |\\arg|` ``pole``: the
    half-plane :math:`\\mathrm{Re}\\,s \\le -\\sigma'` is the disk of diameter
    :math:`[-1, r']` with

    .. math::

        r' = r\\,\\frac{r + \\cos\\phi}{1 + r\\cos\\phi}, \\qquad
        \\sigma' = \\frac{1 - r'}{1 + r'}

    (the circle of centre :math:`(r' - 1)/2` and radius :math:`(1 + r')/2` through
    :math:`r e^{j\\phi}`; :math:`r' = r` at :math:`\\phi = 0`), so that a pole at that angle
    meets the goal's disk. ``None`` for :math:`\\cos\\phi \\le 0` (a pole near
    :math:`z = -1`: the disk through it would exclude the slow poles).

    Examples
    --------
    >>> r = np.exp(-0.5 * 0.1)
    >>> sigma = tightened_abscissa(r * np.exp(0.3j), 0.5, 0.1)
    >>> r_prime = (1 - sigma) / (1 + sigma)   # the circle through -1 and r' holds r e^{0.3j}
    >>> bool(np.isclose(abs(r * np.exp(0.3j) - (r_prime - 1) / 2), (1 + r_prime) / 2))
    True
    """
    phi = abs(float(np.angle(pole)))
    if np.cos(phi) <= 0.0:
        return None
    r = float(np.exp(-float(rate) * float(period)))
    shrunk = r * (r + np.cos(phi)) / (1.0 + r * np.cos(phi))
    return float((1.0 - shrunk) / (1.0 + shrunk))
