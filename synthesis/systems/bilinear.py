"""A sampled-data loop as a continuous one: zero-order hold, then the scaled bilinear map.

A controller that samples :math:`y(kT)` and holds :math:`u` over each period sees the
continuous plant :math:`P(s) = (A, B, C, D)` exactly through its zero-order-hold model
(:func:`~hinfblocks.synthesis.systems.lti.zoh_discretization`), *every input held, the
exogenous ones too* (the convention of :mod:`~hinfblocks.synthesis.sof.sampled`: a
disturbance or reference that is itself the output of a hold; for a continuous input the
sample-instant response differs:
:func:`~hinfblocks.diagrams.tuning.sampled.continuous_input_response`):

.. math::

    x_{k+1} = A_d x_k + B_d \\begin{bmatrix} w_k \\\\ u_k \\end{bmatrix}, \\qquad
    \\begin{bmatrix} A_d & B_d \\\\ 0 & I \\end{bmatrix}
    = \\exp\\!\\left(\\begin{bmatrix} A & B \\\\ 0 & 0 \\end{bmatrix} T\\right),

:math:`C, D` unchanged. The scaled bilinear (Tustin) map

.. math::

    s = \\frac{2}{T}\\,\\frac{z - 1}{z + 1}, \\qquad z = \\frac{1 + sT/2}{1 - sT/2},

sends the unit disk onto the open left half-plane and the unit circle
:math:`z = e^{j\\omega T}` onto the imaginary axis at the *warped* frequency

.. math::

    \\nu = \\frac{2}{T}\\tan\\frac{\\omega T}{2} \\quad \\text{(rad/s, } \\nu = \\omega
    + O(\\omega^3 T^2)\\text{)},

so that the continuous plant :math:`P_c(s) = P_d\\big((1 + sT/2)/(1 - sT/2)\\big)`
(:func:`bilinear_plant`) has :math:`P_c(j\\nu) = P_d(e^{j\\omega T})` and keeps the physical
time scale: its poles are those of :math:`P` to first order in :math:`T` (the unscaled map
:math:`z = (1+s)/(1-s)` shrinks them by :math:`T/2`, which at :math:`T = 10^{-5}` s left the
engine's certificates unsolvable). With :math:`M = (A_d + I)^{-1}`,

.. math::

    A_c = \\frac{2}{T} M (A_d - I), \\quad B_c = \\frac{2}{\\sqrt T} M B_d, \\quad
    C_c = \\frac{2}{\\sqrt T} C M, \\quad D_c = D - C M B_d .

An LFT with a static gain is taken pointwise in the complex variable, so
:math:`F_l(P_c, K)(s) = F_l(P_d, K)(z)`: the same :math:`K` is stable on both, with the same
peak over corresponding bands (a controller with states :math:`K_d(z)` corresponds to
:math:`K_c(s) = K_d(z(s))` of the same order).

The feedthrough is where the two differ: :math:`s = \\infty` is :math:`z = -1`, so

.. math::

    D_c = P_d(-1) = D - C (A_d + I)^{-1} B_d, \\qquad D_{c,yu} \\ne 0

even for a strictly proper :math:`P` (:math:`D_{yu} = 0`): the mapped loop has an algebraic
path from ``u`` to ``y``, well-posed exactly when :math:`I - K D_{c,yu}` is invertible, which
is when the discrete closed loop has no pole at :math:`z = -1`; a stable one has none
(:class:`~hinfblocks.synthesis.structured.sampled.AlgebraicFeedthrough` tunes through it).
A plant mode at the Nyquist frequency (:math:`e^{\\lambda T} = -1`) has no image: a
ValueError naming it and the rate (:func:`zoh_bilinear_plant`).

A decay rate :math:`\\alpha` (1/s) of the continuous loop is the disk
:math:`|z| \\le r = e^{-\\alpha T}`; its image is the disk with diameter
:math:`\\frac{2}{T}[-\\coth(\\alpha T/2), -\\tanh(\\alpha T/2)]`, inside the half-plane
:math:`\\mathrm{Re}\\, s \\le -\\frac{2}{T}\\tanh(\\alpha T/2)` (:func:`disk_decay_abscissa`;
:math:`\\to -\\alpha` as :math:`T \\to 0`) and tangent to it at :math:`z = r`: the half-plane
is necessary for the disk, the same on the positive real axis, and near there the two
boundaries agree to first order (tangent) with a gap of second order in the angle
:math:`\\arg z`: a slow lightly damped pole (:math:`z` near 1 at a small angle) can sit between
them. It is the disk :math:`|z + (1 - r)/2| \\le (1 + r)/2` in :math:`z` (diameter
:math:`[-1, r]`): a pole near :math:`z = -1` (an oscillation near Nyquist) with
:math:`|z| > r` satisfies it.
"""

from __future__ import annotations

import numpy as np

from ..inputs import is_real_number
from .lti import StateSpace, bilinear_equivalent, zoh_discretization
from .plant import GeneralizedPlant

__all__ = ["NYQUIST_MODE_RTOL", "bilinear_plant", "checked_period", "disk_decay_abscissa",
           "tustin_discretization", "warped_band", "zoh_bilinear_plant", "zoh_delayed_plant",
           "zoh_plant"]

#: :math:`\sigma_{\min}(A_d + I)` below this fraction of :math:`\max(1, \|A_d + I\|)` is
#: a mode at :math:`z = -1` (the Nyquist frequency): :math:`M = (A_d + I)^{-1}` would then
#: amplify rounding (about 1e-16 relative in :math:`A_d`) beyond 1e-6 in the mapped plant.
NYQUIST_MODE_RTOL = 1e-10


def checked_period(period, optional: bool = False) -> float | None:
    """``period`` as a positive finite float (s), or a TypeError / ValueError; with
    ``optional``, ``None`` (continuous) is accepted too and returned as it is."""
    if optional and period is None:
        return None
    if not is_real_number(period):
        raise TypeError(f"period must be a number of seconds{' or None' if optional else ''}; "
                        f"got {type(period).__name__}")
    value = float(period)
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"period must be a positive finite number of seconds"
                         f"{' (or None: continuous)' if optional else ''}; got {period!r}")
    return value


def zoh_plant(plant: GeneralizedPlant, period: float) -> GeneralizedPlant:
    """The generalized plant with every input behind a zero-order hold of ``period`` s.

    Every output at :math:`t_k` reads the inputs held from :math:`t_k` on (:math:`C x_k + D
    [w_k; u_k]`): the measurement of a controller that samples after its own update. Drake's
    sampled blocks read it before (:math:`y_k` with :math:`u_{k-1}` where :math:`D_{yu} \\ne
    0`): :func:`zoh_delayed_plant`, the same model
    when :math:`D_{yu} = 0` (the SEA's plant (8), whose ``y`` has no feedthrough from ``u``).
    """
    return GeneralizedPlant(zoh_discretization(plant.system, period), plant.inputs,
                            plant.outputs, plant.state_names)


def bilinear_plant(plant: GeneralizedPlant, period: float) -> GeneralizedPlant:
    """The continuous plant :math:`P_c(s) = P_d\\big((1 + sT/2)/(1 - sT/2)\\big)` of a
    discrete one sampled every ``period`` s (module docstring), signals kept (``plant`` is
    read as discrete whatever its ``dt``).

    Raises
    ------
    ValueError
        A mode at :math:`z = -1` (:data:`NYQUIST_MODE_RTOL`): it has no image.
    """
    period = checked_period(period)
    system = plant.system
    shifted = system.A + np.eye(system.n_states)
    if system.n_states:
        singular = np.linalg.svd(shifted, compute_uv=False)
        if singular[-1] < NYQUIST_MODE_RTOL * max(1.0, singular[0]):
            raise ValueError(f"the discrete plant sampled every {period:g} s has a mode at "
                             f"z = -1 (sigma_min(A_d + I) = {singular[-1]:.3g}): a mode at "
                             f"the Nyquist frequency pi/T = {np.pi / period:.6g} rad/s has "
                             "no bilinear image; change the sample period")
    unit = bilinear_equivalent(system)
    scale = 2.0 / period
    mapped = StateSpace(scale * unit.A, np.sqrt(scale) * unit.B, np.sqrt(scale) * unit.C,
                        unit.D)
    return GeneralizedPlant(mapped, plant.inputs, plant.outputs, plant.state_names)


def zoh_bilinear_plant(plant: GeneralizedPlant, period: float, *,
                       delayed: tuple[str, str] | None = None) -> GeneralizedPlant:
    """The scaled bilinear equivalent of the continuous ``plant`` behind a zero-order hold of
    ``period`` s on every input: the continuous plant a static gain sampled every ``period``
    s sees, in the warped frequency :math:`\\nu = (2/T) \\tan(\\omega T / 2)` (module
    docstring). With ``delayed = (measured, control)`` the held model is
    :func:`zoh_delayed_plant`'s (the measurement reads the control held over the previous
    period, as sampled blocks that update together do); without it, or for a plant without
    that feedthrough, the plain zero-order-hold model.

    Raises
    ------
    TypeError
        ``delayed`` that is not a pair.
    ValueError
        A mode of ``plant`` at the Nyquist frequency of the rate (:math:`e^{\\lambda T}
        \\approx -1`, e.g. an undamped 1 rad/s mode sampled every π s), named.

    Examples
    --------
    A lag :math:`1/(s + 1)` sampled every 0.1 s: :math:`P_d(z) = b/(z - a)` with
    :math:`a = e^{-0.1}`, :math:`b = 1 - a`; its mapped feedthrough is :math:`P_d(-1) =
    -b/(1 + a)` and its gain at 2 rad/s is :math:`|P_d(e^{0.2j})|`:

    >>> from hinfblocks.synthesis.systems.lti import StateSpace
    >>> lag = GeneralizedPlant.from_system(StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.0]]),
    ...                                    inputs=[("u", 1)], outputs=[("y", 1)])
    >>> mapped = zoh_bilinear_plant(lag, 0.1)
    >>> a = np.exp(-0.1); b = 1 - a
    >>> bool(np.isclose(mapped.D("y", "u")[0, 0], -b / (1 + a)))
    True
    >>> nu = 2 / 0.1 * np.tan(2.0 * 0.1 / 2)
    >>> bool(np.isclose(abs(mapped.system.evaluate(1j * nu)[0, 0]),
    ...                 abs(b / (np.exp(0.2j) - a))))
    True
    """
    period = checked_period(period)
    if delayed is not None and not (isinstance(delayed, tuple | list) and len(delayed) == 2):
        raise TypeError(f"delayed must be a (measured, control) pair of signal names or None; "
                        f"got {delayed!r}")
    held = zoh_plant(plant, period) if delayed is None else \
        zoh_delayed_plant(plant, period, *delayed)
    try:
        return bilinear_plant(held, period)
    except ValueError as error:
        if "mode at z = -1" not in str(error):
            raise
        modes = np.linalg.eigvals(plant.A)
        near = modes[np.argsort(np.abs(np.exp(modes * period) + 1.0))[:2]]
        raise ValueError(f"the plant has a mode at the Nyquist frequency pi/T = "
                         f"{np.pi / period:.6g} rad/s of the sample period T = {period:g} s "
                         f"(eigenvalues {np.round(near, 6).tolist()}: e^(lambda T) = -1, "
                         "the discrete loop cannot tell it from its alias and the bilinear "
                         "map has no image of it); sample at another rate") from None


def zoh_delayed_plant(plant: GeneralizedPlant, period: float, measured: str = "y",
                      control: str = "u") -> GeneralizedPlant:
    r"""The zero-order-hold model of the continuous ``plant`` as a sampled controller reads
    it when its update at :math:`t_k` sees the control held *before* it: a discrete plant
    (``dt = period``) without feedthrough from ``control`` to ``measured``.

    Drake's periodic updates at :math:`t_k = kT` all read their inputs in the context before
    any of them is applied: the held control there is still :math:`u_{k-1}`, so the plant's
    direct feedthrough :math:`D_{yu}` (or another sampled block's output, a sampled cascade,
    which is a feedthrough of the cut plant) gives the measurement

    .. math::

        y_k = y(t_k) = C_y x_k + D_{yw} w_k + D_{yu} u_{k-1},

    one sample late, while the other outputs keep reading the held value from :math:`t_k` on,
    :math:`z_k = C_z x_k + D_{zw} w_k + D_{zu} u_k` (what :func:`zoh_plant
    <hinfblocks.synthesis.sof.sampled.zoh_plant>` gives every output). With the delay states
    :math:`\xi_k = E u_{k-1}`, :math:`E` the rows of the identity for the columns :math:`J`
    of :math:`D_{yu}` that are not zero (only those are delayed),

    .. math::

        \begin{bmatrix} x_{k+1} \\ \xi_{k+1} \end{bmatrix} =
        \begin{bmatrix} A_d & 0 \\ 0 & 0 \end{bmatrix}
        \begin{bmatrix} x_k \\ \xi_k \end{bmatrix} +
        \begin{bmatrix} B_{d,w} & B_{d,u} \\ 0 & E \end{bmatrix}
        \begin{bmatrix} w_k \\ u_k \end{bmatrix}, \qquad
        \begin{bmatrix} z_k \\ y_k \end{bmatrix} =
        \begin{bmatrix} C_z & 0 \\ C_y & D_{yu} E^T \end{bmatrix}
        \begin{bmatrix} x_k \\ \xi_k \end{bmatrix} +
        \begin{bmatrix} D_{zw} & D_{zu} \\ D_{yw} & 0 \end{bmatrix}
        \begin{bmatrix} w_k \\ u_k \end{bmatrix}

    (:math:`A_d, B_d` of :func:`~hinfblocks.synthesis.systems.lti.zoh_discretization`; state
    ``[x; ξ]``, :math:`\xi_0` the held value at :math:`t = 0`). Every input is held, as in
    :func:`zoh_plant <hinfblocks.synthesis.sof.sampled.zoh_plant>`; a plant with
    :math:`D_{yu} = 0` gets that model itself, the same arrays. A sampled loop closed on it
    is always well posed (:math:`u_k` depends on :math:`y_k` only).

    Examples
    --------
    A lag :math:`\dot x = -x + u`, :math:`y = x + 0.5 u` sampled every 0.1 s: one delay state,
    and :math:`y_k = x_k + 0.5\, u_{k-1}`:

    >>> from hinfblocks.synthesis.systems.lti import StateSpace
    >>> lag = GeneralizedPlant.from_system(StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.5]]),
    ...                                    inputs=[("u", 1)], outputs=[("y", 1)])
    >>> held = zoh_delayed_plant(lag, 0.1)
    >>> held.n_states, held.C("y").tolist(), held.D("y", "u").tolist()
    (2, [[1.0, 0.5]], [[0.0]])
    """
    period = checked_period(period)
    held = zoh_plant(plant, period)
    system = held.system
    rows, columns = plant.output_slice(measured), plant.input_slice(control)
    late = np.flatnonzero(np.any(system.D[rows, columns] != 0.0, axis=0))
    if not late.size:
        return held
    n, q = system.n_states, late.size
    A = np.zeros((n + q, n + q))
    A[:n, :n] = system.A
    B = np.vstack([system.B, np.zeros((q, system.n_inputs))])
    B[n + np.arange(q), columns.start + late] = 1.0
    C = np.hstack([system.C, np.zeros((system.n_outputs, q))])
    C[rows, n:] = system.D[rows, columns][:, late]
    D = system.D.copy()
    D[rows, columns] = 0.0
    names = None if plant.state_names is None else plant.state_names + tuple(
        f"{control}[{j}] held before t_k" for j in late)
    return GeneralizedPlant(StateSpace(A, B, C, D, dt=period), plant.inputs, plant.outputs,
                            names)


def warped_band(band: tuple[float, float], period: float) -> tuple[float, float]:
    """A band :math:`[\\omega_{lo}, \\omega_{hi}]` in rad/s as the mapped plant's
    :math:`\\frac{2}{T}[\\tan(\\omega_{lo} T/2), \\tan(\\omega_{hi} T/2)]` (rad/s).

    An infinite upper end is the Nyquist frequency :math:`\\pi/T` (:math:`\\nu = \\infty`):
    a sampled loop's response repeats beyond it. A finite end at or beyond it has no image
    (the band folds onto itself): a ValueError naming the rate needed.

    Examples
    --------
    >>> lo, hi = warped_band((0.0, 10.0), 0.01)   # 200 tan(0.05)
    >>> lo, round(hi, 6)
    (0.0, 10.008342)
    """
    lo, hi = (float(v) for v in band)
    period = checked_period(period)
    nyquist = np.pi / period
    for edge in (lo, hi):
        if np.isfinite(edge) and edge * period >= np.pi:
            raise ValueError(
                f"the band ({lo:g}, {hi:g}) rad/s reaches the Nyquist frequency pi/T = "
                f"{nyquist:.6g} rad/s of the sample period T = {period:g} s (omega T = "
                f"{edge * period:.4g} >= pi): sample faster than {edge / np.pi:.6g} Hz "
                f"(T < {np.pi / edge:.6g} s) or narrow the band")
    scale = 2.0 / period
    top = np.inf if not np.isfinite(hi) else scale * float(np.tan(hi * period / 2.0))
    return scale * float(np.tan(lo * period / 2.0)), top


def disk_decay_abscissa(rate: float, period: float) -> float:
    """:math:`\\frac{2}{T}\\tanh(\\alpha T / 2)` (1/s): the mapped plant's half-plane
    :math:`\\mathrm{Re}\\,s \\le -\\frac{2}{T}\\tanh(\\alpha T/2)` that holds the image of the
    disk :math:`|z| \\le e^{-\\alpha T}` (module docstring; necessary for the disk, exact on
    the positive real axis; :math:`\\alpha + O(\\alpha^3 T^2)`).

    Examples
    --------
    >>> r = np.exp(-0.5 * 0.1)   # the disk of 0.5 1/s sampled every 0.1 s
    >>> bool(np.isclose(-disk_decay_abscissa(0.5, 0.1), 2 / 0.1 * (r - 1) / (r + 1)))
    True
    """
    period = checked_period(period)
    return 2.0 / period * float(np.tanh(float(rate) * period / 2.0))


def tustin_discretization(system: StateSpace, period: float) -> StateSpace:
    """The discrete system :math:`G_d(z) = G_c\\big(\\frac{2}{T}\\frac{z - 1}{z + 1}\\big)` of a
    continuous one (Tustin), the inverse of the scaled map (:func:`bilinear_plant`): with
    :math:`N = (I - A T/2)^{-1}`,

    .. math::

        A_d = N (I + A T/2), \\quad B_d = T N B, \\quad C_d = C N, \\quad
        D_d = D + \\tfrac{T}{2}\\, C N B

    (SciPy's ``cont2discrete(..., method="bilinear")``), ``dt = period``. Mapped back,
    :math:`G_d(z(s)) = G_c(s)` exactly: a continuous controller the engine tunes on the
    mapped plant is this discrete one on the sampled plant. A ValueError if
    :math:`I - AT/2` is singular (a pole at :math:`s = 2/T`).

    Examples
    --------
    A PI :math:`2 + 5/s` sampled every 0.1 s: :math:`2 + 5\\,\\frac{T}{2}\\frac{z + 1}{z - 1}`,
    at :math:`z = -1` just :math:`2`:

    >>> pi = tustin_discretization(StateSpace([[0.0]], [[1.0]], [[5.0]], [[2.0]]), 0.1)
    >>> round(float(pi.evaluate(-1.0)[0, 0].real), 12)
    2.0
    """
    period = checked_period(period)
    n = system.n_states
    left = np.eye(n) - system.A * period / 2.0
    if n and np.linalg.svd(left, compute_uv=False)[-1] < NYQUIST_MODE_RTOL * max(
            1.0, np.linalg.norm(left, 2)):
        raise ValueError(f"the continuous system has a pole at s = 2/T = {2.0 / period:.6g} "
                         "1/s: it has no Tustin discretization at this period")
    N = np.linalg.inv(left) if n else np.zeros((0, 0))
    B = period * N @ system.B
    return StateSpace(N @ (np.eye(n) + system.A * period / 2.0), B, system.C @ N,
                      system.D + system.C @ B / 2.0, dt=period)
