"""The cable-driven series elastic actuator (SEA) of Yu & Zou (2019): one source of truth.

All quantities are referred to the motor shaft, as in the paper (section 2.1):
angles in rad, speeds in rad/s, torques in N·m, stiffnesses in N·m/rad.

The two springs in series are lumped into :math:`K_s`; the cable's mass and
compliance are neglected, so the interaction torque is

.. math::

    \\tau_h = K_s (\\varphi_m - \\varphi_h), \\qquad \\dot\\varphi_m = \\omega_m,
    \\qquad \\omega_m = V(s)\\,\\omega_d .

The paper identifies the map from commanded speed to torque (eq. 30)

.. math::

    G_1(s) = \\frac{\\tau_h(s)}{\\omega_d(s)} = \\frac{-0.1064 s - 279.4}
             {s^3 + 81.64 s^2 + 5821 s + 1389},

so the velocity loop that makes the physical chain reproduce it is
:math:`V(s) = s\\,G_1(s) / K_s`, and with the handle moving,
:math:`\\tau_h = -K_s \\varphi_h + G_1(s)\\,\\omega_d` (eq. 6).

Note what the identification implies: :math:`G_1(0) = -0.201` N·m·s/rad is
finite, so :math:`V(s)` has a zero at the origin which cancels the motor-angle
integrator. In the physical chain that integrator survives as a mode at
:math:`s = 0` that no input reaches (a constant motor-angle offset, i.e. a
spring preload); the identified model drops it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...inputs import is_real_number
from ...systems.interop import siso_coefficients
from ...systems.lti import (
    StateSpace,
    is_stable,
    transfer_function_to_state_space,
    zoh_discretization,
)

__all__ = ["BAND_HZ", "G1_DENOMINATOR", "G1_NUMERATOR", "SAMPLE_RATE_HZ", "SPEED_LIMIT",
           "SPRING_STIFFNESS", "WEIGHT_DENOMINATOR", "WEIGHT_NUMERATOR", "SeaParameters",
           "SeaSpecification",
           "characteristic_polynomial", "check_desired_stiffness", "check_gain",
           "closed_loop_responses", "interaction_impedance", "resolve_desired_stiffness",
           "sampled_loop_poles", "weight", "weight_coefficients"]

#: Lumped stiffness of the two springs in series, N·m/rad (section 4).
SPRING_STIFFNESS = 0.0484
#: Identified G₁(s) = τ_h/ω_d, eq. (30): numerator and denominator, highest power first.
G1_NUMERATOR = (-0.1064, -279.4)
G1_DENOMINATOR = (1.0, 81.64, 5821.0, 1389.0)
#: Tracking-error weight W_e(s) = (s + 60)/(s + 0.3), eq. (29).
WEIGHT_NUMERATOR = (1.0, 60.0)
WEIGHT_DENOMINATOR = (1.0, 0.3)
#: Motor speed saturation, rad/s (section 4: γ_u = 44).
SPEED_LIMIT = 44.0
#: Sample rate of the experiment's data-acquisition loop, Hz.
SAMPLE_RATE_HZ = 2000.0
#: Upper edge of the human interaction band, Hz (ω_l = 10π rad/s).
BAND_HZ = 5.0


#: What a TypeError adds when a transfer-function object is passed as coefficients.
_TF_HINT = (" (a transfer function: use SeaParameters.from_transfer_function(spring_stiffness, "
            "g1))")


def _coefficient_tuple(name: str, value) -> tuple[float, ...]:
    """``value`` as a tuple of floats, or a TypeError naming what was expected."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise TypeError(f"{name} must be a sequence of numbers (highest power first); got "
                        f"{type(value).__name__}{_TF_HINT if hasattr(value, 'den') else ''}")
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{name} must be a sequence of numbers (highest power first); got "
                        f"{value!r}") from error
    if array.ndim != 1:
        raise TypeError(f"{name} must be a 1-D sequence of numbers (highest power first); got "
                        f"shape {array.shape}")
    return tuple(float(c) for c in array)


def _check_positive(name: str, value, unit: str) -> float:
    if not is_real_number(value):
        raise TypeError(f"{name} must be a number in {unit}; got {type(value).__name__}")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite {unit}; got {value}")
    return float(value)


@dataclass(frozen=True)
class SeaParameters:
    """Parameters of the SEA model.

    Attributes
    ----------
    spring_stiffness : float
        :math:`K_s` in N·m/rad (> 0).
    g1_numerator, g1_denominator : tuple of float
        The identified :math:`G_1(s)` (N·m per rad/s), highest power first;
        strictly proper. For a transfer-function object (python-control,
        SciPy) use :meth:`from_transfer_function`.

    Raises
    ------
    TypeError
        A coefficient argument that is not a sequence of numbers (e.g. a
        transfer-function object).
    ValueError
        A non-positive spring, non-finite coefficients or an improper :math:`G_1`.

    Examples
    --------
    >>> SeaParameters(0.1, (-0.2, -500.0), (1.0, 120.0, 8000.0, 2000.0)).g1().n_states
    3
    """

    spring_stiffness: float = SPRING_STIFFNESS
    g1_numerator: tuple[float, ...] = field(default=G1_NUMERATOR)
    g1_denominator: tuple[float, ...] = field(default=G1_DENOMINATOR)

    def __post_init__(self):
        object.__setattr__(self, "spring_stiffness",
                           _check_positive("spring_stiffness", self.spring_stiffness, "N·m/rad"))
        for name in ("g1_numerator", "g1_denominator"):
            object.__setattr__(self, name, _coefficient_tuple(name, getattr(self, name)))
        num = np.trim_zeros(np.asarray(self.g1_numerator, float), "f")
        den = np.trim_zeros(np.asarray(self.g1_denominator, float), "f")
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise ValueError("G1 coefficients must be finite; got numerator "
                             f"{self.g1_numerator} and denominator {self.g1_denominator}")
        if den.size < 2 or num.size >= den.size:
            raise ValueError(
                "G1 must be strictly proper (numerator degree below denominator degree); "
                f"got numerator {tuple(num)} and denominator {tuple(den)}"
            )

    @classmethod
    def from_transfer_function(cls, spring_stiffness: float, g1) -> SeaParameters:
        """The SEA of spring :math:`K_s` (N·m/rad) and identified :math:`G_1(s)` (N·m per rad/s).

        Parameters
        ----------
        spring_stiffness : float
            :math:`K_s` in N·m/rad.
        g1 : tuple or transfer-function object
            ``(numerator, denominator)`` (highest power first), a python-control
            ``TransferFunction`` or a SciPy ``TransferFunction``/``lti``, continuous
            time, SISO, strictly proper.

        Examples
        --------
        >>> sea = SeaParameters.from_transfer_function(0.1, ([-0.2, -500], [1, 120, 8000, 2000]))
        >>> sea.g1_numerator
        (-0.2, -500.0)
        """
        numerator, denominator = siso_coefficients(g1)
        return cls(spring_stiffness, tuple(numerator), tuple(denominator))

    def g1(self) -> StateSpace:
        """:math:`G_1(s)` (ω_d → τ_h with the handle fixed) in controllable form."""
        return transfer_function_to_state_space(self.g1_numerator, self.g1_denominator)

    def velocity_loop_transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        """:math:`V(s) = s\\,G_1(s)/K_s` as (numerator, denominator), highest power first."""
        num = np.polymul(self.g1_numerator, [1.0, 0.0]) / self.spring_stiffness
        return np.trim_zeros(num, "f"), np.asarray(self.g1_denominator, float)

    def velocity_loop(self) -> StateSpace:
        """:math:`V(s)` (ω_d → ω_m) in controllable form."""
        return transfer_function_to_state_space(*self.velocity_loop_transfer_function())

    def scaled(self, spring_factor: float = 1.0) -> SeaParameters:
        """The same actuator with the spring scaled by ``spring_factor``.

        The spring scales both the :math:`-K_s\\varphi_h` path and
        :math:`G_1` (since :math:`\\tau_h = K_s(\\varphi_m - \\varphi_h)`), while the
        velocity loop :math:`V` stays the same.
        """
        return SeaParameters(
            self.spring_stiffness * spring_factor,
            tuple(np.asarray(self.g1_numerator, float) * spring_factor),
            self.g1_denominator,
        )


def weight_coefficients(weight) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``(numerator, denominator)`` of an error weight :math:`W_e(s)`, checked proper and stable.

    ``weight`` is a ``(numerator, denominator)`` pair (highest power first), a
    python-control ``TransferFunction`` or a SciPy ``TransferFunction``/``lti``.

    Raises
    ------
    TypeError
        Not a SISO transfer function.
    ValueError
        Non-finite coefficients, an improper weight, or a pole with
        :math:`\\operatorname{Re} \\ge 0` (the weighted error must stay bounded).
    """
    numerator, denominator = siso_coefficients(weight)
    num = np.trim_zeros(numerator, "f")
    den = np.trim_zeros(denominator, "f")
    if den.size == 0 or num.size == 0 or num.size > den.size:
        raise ValueError(f"the weight W_e must be proper and non-zero (numerator degree <= "
                         f"denominator degree); got numerator {numerator.tolist()} and "
                         f"denominator {denominator.tolist()}")
    poles = np.roots(den)
    if not is_stable(poles):
        raise ValueError(f"the weight W_e must be stable; its poles are "
                         f"{np.round(poles, 6).tolist()} (numerator {numerator.tolist()}, "
                         f"denominator {denominator.tolist()})")
    return tuple(float(c) for c in num), tuple(float(c) for c in den)


@dataclass(frozen=True)
class SeaSpecification:
    """What a design for an SEA asks beside its plant: the error weight, band and speed limit.

    The one source of these settings (the paper's values by default), read by
    :func:`~hinfblocks.synthesis.models.sea.problems.sea_problem` and the plant
    files of :mod:`~hinfblocks.synthesis.models.sea.plant_file`.

    Attributes
    ----------
    weight_numerator, weight_denominator : tuple of float
        :math:`W_e(s)` of eq. (29), highest power first; proper and stable
        (default :math:`(s + 60)/(s + 0.3)`).
    band_hz : float
        Interaction band :math:`\\omega_l / 2\\pi` in Hz (default 5).
    speed_limit : float or None
        Commanded-speed saturation of the motor in rad/s (default 44); ``None``
        for none.
    """

    weight_numerator: tuple[float, ...] = WEIGHT_NUMERATOR
    weight_denominator: tuple[float, ...] = WEIGHT_DENOMINATOR
    band_hz: float = BAND_HZ
    speed_limit: float | None = SPEED_LIMIT

    def __post_init__(self):
        num, den = weight_coefficients((self.weight_numerator, self.weight_denominator))
        object.__setattr__(self, "weight_numerator", num)
        object.__setattr__(self, "weight_denominator", den)
        object.__setattr__(self, "band_hz", _check_positive("band_hz", self.band_hz, "Hz"))
        if self.speed_limit is not None:
            object.__setattr__(self, "speed_limit",
                               _check_positive("speed_limit", self.speed_limit, "rad/s"))

    @classmethod
    def from_weight(cls, weight=None, band_hz: float = BAND_HZ,
                    speed_limit: float | None = SPEED_LIMIT) -> SeaSpecification:
        """The specification with ``weight`` given as a transfer function (see
        :func:`weight_coefficients`; ``None``: the paper's)."""
        num, den = (WEIGHT_NUMERATOR, WEIGHT_DENOMINATOR) if weight is None \
            else weight_coefficients(weight)
        return cls(num, den, band_hz, speed_limit)

    def weight(self) -> StateSpace:
        """:math:`W_e(s)` in controllable form."""
        return transfer_function_to_state_space(self.weight_numerator, self.weight_denominator)


def weight(specification: SeaSpecification | None = None) -> StateSpace:
    """The error weight :math:`W_e(s)` of ``specification`` (default: eq. (29) of the paper)."""
    return (specification or SeaSpecification()).weight()


def check_gain(gain) -> np.ndarray:
    """Validate a static output-feedback gain ``K = [K1, K2]`` on ``y = [τ_h, e]``."""
    k = np.asarray(gain, dtype=float).reshape(-1)
    if k.size != 2:
        raise ValueError(f"gain must have 2 entries [K1, K2] (on y = [tau_h, e]); got {k.size}")
    if not np.all(np.isfinite(k)):
        raise ValueError(f"gain must be finite; got {k.tolist()}")
    return k


def check_desired_stiffness(desired_stiffness: float) -> float:
    """Validate K_d (= Z_d) in N·m/rad."""
    kd = float(desired_stiffness)
    if not np.isfinite(kd) or kd < 0:
        raise ValueError(f"desired_stiffness (K_d) must be finite and >= 0 N·m/rad; got {kd}")
    return kd


def resolve_desired_stiffness(stiffness_ratio: float | None, desired_stiffness: float | None,
                              params: SeaParameters) -> float:
    """K_d in N·m/rad from exactly one of ``stiffness_ratio`` (Z_d/K_s) or ``desired_stiffness``."""
    if (stiffness_ratio is None) == (desired_stiffness is None):
        raise ValueError(
            "give exactly one of stiffness_ratio (Z_d/K_s) or desired_stiffness (K_d in N·m/rad); "
            f"got stiffness_ratio={stiffness_ratio}, desired_stiffness={desired_stiffness}"
        )
    if stiffness_ratio is not None:
        ratio = float(stiffness_ratio)
        if not np.isfinite(ratio) or ratio < 0:
            raise ValueError(f"stiffness_ratio must be finite and >= 0; got {stiffness_ratio}")
        return ratio * params.spring_stiffness
    return check_desired_stiffness(desired_stiffness)


def closed_loop_responses(gain, desired_stiffness: float, s: np.ndarray,
                          params: SeaParameters | None = None) -> dict[str, np.ndarray]:
    """Closed-loop transfer functions of the stiffness-rendering loop at complex points ``s``.

    With :math:`u = \\omega_d = K_1 \\tau_h + K_2 e`, :math:`e = -K_d\\varphi_h - \\tau_h`
    and :math:`\\tau_h = -K_s\\varphi_h + G_1 \\omega_d`, writing :math:`a = K_1 - K_2`
    and :math:`b = a K_s + K_2 K_d`:

    .. math::

        T_{wu} = \\frac{-b}{1 - a G_1}, \\qquad
        T_{we} = (K_s - K_d) - G_1 T_{wu}, \\qquad
        T_{w\\tau_h} = -K_s + G_1 T_{wu}.

    Only :math:`a` and :math:`b` matter: the loop has two effective gain
    parameters, and its characteristic polynomial is :math:`D_1(s) - a N_1(s)`
    for :math:`G_1 = N_1/D_1`.

    Returns
    -------
    dict
        ``"u"``, ``"e"``, ``"tau_h"``: arrays of the same shape as ``s``.
    """
    params = params or SeaParameters()
    k1, k2 = check_gain(gain)
    kd = check_desired_stiffness(desired_stiffness)
    ks = params.spring_stiffness
    s = np.asarray(s, dtype=complex)
    g1 = np.polyval(params.g1_numerator, s) / np.polyval(params.g1_denominator, s)
    a = k1 - k2
    b = a * ks + k2 * kd
    t_wu = -b / (1.0 - a * g1)
    return {"u": t_wu, "e": (ks - kd) - g1 * t_wu, "tau_h": -ks + g1 * t_wu}


def characteristic_polynomial(gain, params: SeaParameters | None = None) -> np.ndarray:
    """:math:`D_1(s) - (K_1 - K_2) N_1(s)`: its roots are the SEA loop's poles."""
    params = params or SeaParameters()
    k1, k2 = check_gain(gain)
    return np.polysub(np.asarray(params.g1_denominator, float),
                      (k1 - k2) * np.asarray(params.g1_numerator, float))


def interaction_impedance(gain, desired_stiffness: float,
                          params: SeaParameters | None = None) -> StateSpace:
    """The rendered impedance :math:`Z(s) = \\tau_h(s) / (-\\varphi_h(s))` of eq. (1), N·m/rad.

    With :math:`G_1 = C(sI - A)^{-1}B`, :math:`\\tau_h = Cx - K_s\\varphi_h` and
    :math:`\\omega_d = a\\tau_h - K_2K_d\\varphi_h` (:math:`a = K_1 - K_2`):

    .. math::

        \\dot x = (A + aBC)\\,x - (aK_s + K_2K_d)\\,B\\,\\varphi_h, \\qquad
        Z = -C x + K_s .

    The ideal rendering is :math:`Z = K_d`; the port seen by the hand in
    velocity is :math:`\\hat Z(s) = Z(s)/s` (Fig. 5).
    """
    params = params or SeaParameters()
    k1, k2 = check_gain(gain)
    kd = check_desired_stiffness(desired_stiffness)
    g1 = params.g1()
    ks = params.spring_stiffness
    a = k1 - k2
    return StateSpace(g1.A + a * g1.B @ g1.C, -(a * ks + k2 * kd) * g1.B, -g1.C, [[ks]])


def sampled_loop_poles(gain, rate_hz: float, params: SeaParameters | None = None) -> np.ndarray:
    """Poles :math:`z` of the SEA loop sampled at ``rate_hz`` behind a zero-order hold.

    With :math:`(A_d, B_d)` the exact ZOH discretization of :math:`G_1 = C(sI - A)^{-1}B`
    and :math:`\\omega_d[k] = a\\,\\tau_h[k] + \\dots` (:math:`a = K_1 - K_2`; the hand's
    motion only drives the loop), the sampled loop is
    :math:`x[k+1] = (A_d + aB_dC)\\,x[k]`: stable when every :math:`|z| < 1`. The
    physical cable chain adds its input-unreachable motor-angle mode at :math:`z = 1`.
    """
    params = params or SeaParameters()
    k1, k2 = check_gain(gain)
    rate = float(rate_hz)
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"rate_hz must be a positive sample rate in Hz; got {rate_hz}")
    g1 = params.g1()
    sampled = zoh_discretization(g1, 1.0 / rate)
    return np.linalg.eigvals(sampled.A + (k1 - k2) * sampled.B @ g1.C)
