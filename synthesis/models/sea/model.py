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

from ...systems.lti import StateSpace, transfer_function_to_state_space, zoh_discretization

__all__ = ["BAND_HZ", "G1_DENOMINATOR", "G1_NUMERATOR", "SAMPLE_RATE_HZ", "SPEED_LIMIT",
           "SPRING_STIFFNESS", "WEIGHT_DENOMINATOR", "WEIGHT_NUMERATOR", "SeaParameters",
           "characteristic_polynomial", "check_desired_stiffness", "check_gain",
           "closed_loop_responses", "interaction_impedance", "resolve_desired_stiffness",
           "sampled_loop_poles", "weight"]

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


@dataclass(frozen=True)
class SeaParameters:
    """Parameters of the SEA model.

    Attributes
    ----------
    spring_stiffness : float
        :math:`K_s` in N·m/rad (> 0).
    g1_numerator, g1_denominator : tuple of float
        The identified :math:`G_1(s)` (N·m per rad/s), highest power first;
        strictly proper with a monic-able denominator.
    """

    spring_stiffness: float = SPRING_STIFFNESS
    g1_numerator: tuple[float, ...] = field(default=G1_NUMERATOR)
    g1_denominator: tuple[float, ...] = field(default=G1_DENOMINATOR)

    def __post_init__(self):
        if not (np.isfinite(self.spring_stiffness) and self.spring_stiffness > 0):
            raise ValueError(
                f"spring_stiffness must be a positive finite N·m/rad; got {self.spring_stiffness}"
            )
        num = np.trim_zeros(np.asarray(self.g1_numerator, float), "f")
        den = np.trim_zeros(np.asarray(self.g1_denominator, float), "f")
        if den.size < 2 or num.size >= den.size:
            raise ValueError(
                "G1 must be strictly proper (numerator degree below denominator degree); "
                f"got numerator {tuple(num)} and denominator {tuple(den)}"
            )
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise ValueError("G1 coefficients must be finite")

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


def weight() -> StateSpace:
    """The error weight :math:`W_e(s)` of eq. (29)."""
    return transfer_function_to_state_space(WEIGHT_NUMERATOR, WEIGHT_DENOMINATOR)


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
