"""A sampled-data loop as a continuous one: zero-order hold, then the bilinear (Cayley) map.

A controller that samples :math:`y(kT)` and holds :math:`u` over each period sees the
continuous plant :math:`P(s) = (A, B, C, D)` exactly through its zero-order-hold model
(:func:`~hinfblocks.synthesis.systems.lti.zoh_discretization`; every input held, the
exogenous ones too, :mod:`~hinfblocks.synthesis.sof.sampled`):

.. math::

    x_{k+1} = A_d x_k + B_d \\begin{bmatrix} w_k \\\\ u_k \\end{bmatrix}, \\qquad
    \\begin{bmatrix} A_d & B_d \\\\ 0 & I \\end{bmatrix}
    = \\exp\\!\\left(\\begin{bmatrix} A & B \\\\ 0 & 0 \\end{bmatrix} T\\right),

:math:`C, D` unchanged. The bilinear map :math:`z = (1 + s)/(1 - s)`, i.e.
:math:`s = (z - 1)/(z + 1)`, sends the unit disk onto the open left half-plane and the unit
circle :math:`z = e^{j\\theta}` onto the imaginary axis at

.. math::

    \\nu = \\tan(\\theta / 2), \\qquad \\theta = \\omega T

(:math:`\\nu` dimensionless: the *warped* frequency of the mapped plant, :math:`\\omega` in
rad/s, :math:`\\theta` in rad/sample), so that the continuous plant
:math:`P_c(s) = P_d\\big((1 + s)/(1 - s)\\big)`
(:func:`~hinfblocks.synthesis.systems.lti.bilinear_equivalent`) has
:math:`P_c(j\\tan(\\omega T/2)) = P_d(e^{j\\omega T})`. An LFT with a static gain is taken
pointwise in the complex variable, so :math:`F_l(P_c, K)(s) = F_l(P_d, K)(z)`: the same
:math:`K` is stable on both, with the same peak over corresponding bands (a controller with
states :math:`K_d(z)` corresponds to :math:`K_c(s) = K_d((1+s)/(1-s))` of the same order).

The feedthrough is where the two differ: :math:`s = \\infty` is :math:`z = -1`, so

.. math::

    D_c = P_d(-1) = D - C (A_d + I)^{-1} B_d, \\qquad D_{c,yu} \\ne 0

even for a strictly proper :math:`P` (:math:`D_{yu} = 0`): the mapped loop has an algebraic
path from ``u`` to ``y``, well-posed exactly when :math:`I - K D_{c,yu}` is invertible, which
is when the discrete closed loop has no pole at :math:`z = -1`; a stable one has none
(:class:`~hinfblocks.synthesis.structured.sampled.AlgebraicFeedthrough` tunes through it).

A decay rate :math:`\\alpha` (1/s) of the continuous loop is the disk
:math:`|z| \\le r = e^{-\\alpha T}`; its image is the disk with diameter
:math:`[-\\coth(\\alpha T/2), -\\tanh(\\alpha T/2)]`, inside the half-plane
:math:`\\mathrm{Re}\\, s \\le -\\tanh(\\alpha T/2)` (:func:`disk_decay_abscissa`) and tangent to
it at :math:`z = r`: the half-plane is necessary for the disk, the same on the positive real
axis and, to second order, for slow poles (:math:`|s| \\ll 1`, :math:`z` near 1). It is the
disk :math:`|z + (1 - r)/2| \\le (1 + r)/2` in :math:`z` (diameter :math:`[-1, r]`): a pole
near :math:`z = -1` (an oscillation near Nyquist) with :math:`|z| > r` satisfies it.
"""

from __future__ import annotations

import numpy as np

from .lti import bilinear_equivalent, zoh_discretization
from .plant import GeneralizedPlant

__all__ = ["bilinear_plant", "disk_decay_abscissa", "warped_band", "zoh_bilinear_plant"]


def bilinear_plant(plant: GeneralizedPlant) -> GeneralizedPlant:
    """The continuous plant :math:`P_c(s) = P_d((1+s)/(1-s))` of a discrete one (module
    docstring), signals kept (``plant`` is read as discrete whatever its ``dt``)."""
    return GeneralizedPlant(bilinear_equivalent(plant.system), plant.inputs, plant.outputs,
                            plant.state_names)


def zoh_bilinear_plant(plant: GeneralizedPlant, period: float) -> GeneralizedPlant:
    """The bilinear equivalent of the continuous ``plant`` behind a zero-order hold of
    ``period`` s: the continuous plant a static gain sampled every ``period`` s sees, in the
    warped frequency :math:`\\nu = \\tan(\\omega T / 2)` (module docstring).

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
    >>> nu = np.tan(2.0 * 0.1 / 2)
    >>> bool(np.isclose(abs(mapped.system.evaluate(1j * nu)[0, 0]),
    ...                 abs(b / (np.exp(0.2j) - a))))
    True
    """
    return bilinear_plant(GeneralizedPlant(zoh_discretization(plant.system, period),
                                           plant.inputs, plant.outputs, plant.state_names))


def warped_band(band: tuple[float, float], period: float) -> tuple[float, float]:
    """A band :math:`[\\omega_{lo}, \\omega_{hi}]` in rad/s as the mapped plant's
    :math:`[\\tan(\\omega_{lo} T/2), \\tan(\\omega_{hi} T/2)]` (dimensionless).

    An infinite upper end is the Nyquist frequency :math:`\\pi/T` (:math:`\\nu = \\infty`):
    a sampled loop's response repeats beyond it. A finite end at or beyond it has no image
    (the band folds onto itself): a ValueError naming the rate needed.

    Examples
    --------
    >>> lo, hi = warped_band((0.0, 10.0), 0.01)   # tan(0.05)
    >>> lo, round(hi, 8)
    (0.0, 0.05004171)
    """
    lo, hi = (float(v) for v in band)
    period = float(period)
    nyquist = np.pi / period
    for edge in (lo, hi):
        if np.isfinite(edge) and edge * period >= np.pi:
            raise ValueError(
                f"the band ({lo:g}, {hi:g}) rad/s reaches the Nyquist frequency pi/T = "
                f"{nyquist:.6g} rad/s of the sample period T = {period:g} s (omega T = "
                f"{edge * period:.4g} >= pi): sample faster than {edge / np.pi:.6g} Hz "
                f"(T < {np.pi / edge:.6g} s) or narrow the band")
    top = np.inf if not np.isfinite(hi) else float(np.tan(hi * period / 2.0))
    return float(np.tan(lo * period / 2.0)), top


def disk_decay_abscissa(rate: float, period: float) -> float:
    """:math:`\\tanh(\\alpha T / 2)`: the mapped plant's half-plane
    :math:`\\mathrm{Re}\\,s \\le -\\tanh(\\alpha T/2)` that holds the image of the disk
    :math:`|z| \\le e^{-\\alpha T}` (module docstring; necessary for the disk, exact on the
    positive real axis).

    Examples
    --------
    >>> r = np.exp(-0.5 * 0.1)   # the disk of 0.5 1/s sampled every 0.1 s
    >>> bool(np.isclose(-disk_decay_abscissa(0.5, 0.1), (r - 1) / (r + 1)))
    True
    """
    return float(np.tanh(float(rate) * float(period) / 2.0))
