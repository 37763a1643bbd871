"""Tuning goals: what :func:`~hinfblocks.diagrams.tuning.tune` asks of a diagram's loops.

A goal names analysis points (:mod:`~hinfblocks.diagrams.tuning.points`): an
:class:`~hinfblocks.blocks.tunable.AnalysisPoint` block's name, an exported port of the
diagram, or ``"block.port"`` (a subsystem's output port, measured only).

- :class:`GainGoal`: :math:`\\sigma_{\\max}(W(j\\omega)\\,T_{zw}(j\\omega)) \\le \\gamma` on a
  band, :math:`T_{zw}` the closed loop from a signal injected at ``source`` to the signal at
  ``target``. With ``bound=None`` it is the soft goal: its peak is minimized.
- :class:`DecayGoal`: every closed-loop pole the tuned blocks move has real part
  :math:`\\le -\\sigma` (a hard goal); :class:`DampingGoal`: each has damping at least ζ.
- :class:`PassivityGoal`: a port of the closed loop is passive (through its scattering).
- :func:`tracking_goal`, :func:`margin_goal` and :func:`effort_goal`: gain goals stated the way
  one asks for them (a response time and a steady-state error; gain and phase margins at a loop
  point; a bound on the control a reference or disturbance asks of the tuned blocks).

With sampled tuned blocks (``period=T``, :mod:`~hinfblocks.diagrams.tuning.sampled`) every goal
is on the discrete loop of the zero-order-hold model, every input held: a gain goal's peak on
the unit circle, a decay rate the disk :math:`|z| \\le e^{-\\sigma T}`, a damping ratio on the
poles read as :math:`\\ln(z)/T`, passivity of the discrete port on the unit circle, margins of
the discrete loop opened at the point; each class states its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...synthesis.systems.frequency_range import FrequencyRange
from ...synthesis.systems.lti import StateSpace, transfer_function_to_state_space
from ...synthesis.systems.plant import GeneralizedPlant, terminate_port

__all__ = ["DEFAULT_SHORTAGE", "DampingGoal", "DecayGoal", "GainGoal", "Goal", "MarginGoal",
           "PassivityGoal", "band_range", "effort_goal", "margin_goal", "scattering",
           "sensitivity_bound", "tracking_goal"]


def _point_name(value, what: str) -> str:
    if not isinstance(value, str) or not value:
        raise TypeError(f"{what} must be a point name (a non-empty string); got {value!r}")
    return value


def _band(band, band_hz) -> tuple[float, float]:
    if band is not None and band_hz is not None:
        raise ValueError("give band (rad/s) or band_hz (Hz), not both")
    chosen = band if band is not None else (
        None if band_hz is None else tuple(2 * np.pi * float(f) for f in band_hz))
    if chosen is None:
        return 0.0, np.inf
    try:
        lo, hi = (float(v) for v in chosen)
    except (TypeError, ValueError):
        raise ValueError(f"a band is (low, high) in rad/s; got {chosen!r}") from None
    if not (0.0 <= lo < hi) or np.isnan(hi):
        raise ValueError(f"a band needs 0 <= low < high (rad/s); got ({lo}, {hi})")
    return lo, hi


def _weight(weight) -> StateSpace | None:
    """A stable, proper weight: a StateSpace or ``(numerator, denominator)`` (SISO)."""
    if weight is None or isinstance(weight, StateSpace):
        system = weight
    elif isinstance(weight, tuple) and len(weight) == 2:
        system = transfer_function_to_state_space(*weight)
    else:
        raise TypeError("weight must be a StateSpace or a (numerator, denominator) pair; got "
                        f"{type(weight).__name__}")
    if system is not None and system.dt is not None:
        raise ValueError("the weight must be continuous-time (the tuner designs continuous "
                         "loops)")
    if system is not None and not system.is_stable():
        raise ValueError(f"the weight must be stable; its poles are {system.poles()}")
    return system


def band_range(band: tuple[float, float]) -> FrequencyRange:
    """A band ``(low, high)`` (``0 <= low < high <= inf``, rad/s or the warped frequency of
    a sampled loop) as a
    :class:`~hinfblocks.synthesis.systems.frequency_range.FrequencyRange`."""
    lo, hi = band
    if lo == 0.0:
        return FrequencyRange.full() if np.isinf(hi) else FrequencyRange.low(hi)
    return FrequencyRange.high(lo) if np.isinf(hi) else FrequencyRange.middle(lo, hi)


class Goal:
    """Base of the goals: a name and whether it is hard (a constraint)."""

    name: str
    hard: bool


@dataclass(frozen=True)
class GainGoal(Goal):
    """:math:`\\sigma_{\\max}(W(j\\omega)\\,T(j\\omega)) \\le` ``bound`` for ω in the band.

    :math:`T` is the closed loop from the signal injected at ``source`` to the signal at
    ``target`` (units: those of ``target`` per unit of ``source``, times the weight's).

    Parameters
    ----------
    source, target : str
        Point names (module docstring).
    bound : float, optional
        γ of a hard goal; ``None``: the soft goal, whose peak the tuner minimizes (one per
        tuning).
    band : (float, float), optional
        Frequencies in rad/s, ``0 <= low < high <= inf``; default all.
    band_hz : (float, float), optional
        The band in Hz instead.
    weight : StateSpace or (numerator, denominator), optional
        A stable weight :math:`W(s)` on the target signal (sizes: the target's).
    name : str, optional
        For reports; default ``"source -> target"``.

    Examples
    --------
    >>> goal = GainGoal("handle_angle", "torque_error", band_hz=(0.0, 5.0))
    >>> goal.hard, round(goal.band[1], 4), goal.name
    (False, 31.4159, 'handle_angle -> torque_error')
    """

    source: str
    target: str
    bound: float | None = None
    band: tuple[float, float] | None = None
    band_hz: tuple[float, float] | None = None
    weight: object = None
    name: str = ""

    def __post_init__(self):
        _point_name(self.source, "source")
        _point_name(self.target, "target")
        object.__setattr__(self, "band", _band(self.band, self.band_hz))
        object.__setattr__(self, "band_hz", None)
        object.__setattr__(self, "weight", _weight(self.weight))
        if self.bound is not None:
            bound = float(self.bound)
            if not (np.isfinite(bound) and bound > 0):
                raise ValueError(f"bound must be a positive finite gain; got {self.bound!r}")
            object.__setattr__(self, "bound", bound)
        if not self.name:
            object.__setattr__(self, "name", f"{self.source} -> {self.target}")

    @property
    def hard(self) -> bool:
        return self.bound is not None

    @property
    def range(self) -> FrequencyRange:
        """The band as a :class:`~hinfblocks.synthesis.systems.frequency_range.FrequencyRange`."""
        return band_range(self.band)


@dataclass(frozen=True)
class DecayGoal(Goal):
    """Every closed-loop pole the tuned blocks move has :math:`\\mathrm{Re}\\,\\lambda \\le
    -\\sigma` (``rate``, 1/s): transients decay at least as fast as :math:`e^{-\\sigma t}`.
    The modes no tuned block moves (uncontrollable from its outputs or unobservable at its
    inputs) need only be stable. A hard goal."""

    rate: float
    name: str = ""

    def __post_init__(self):
        rate = float(self.rate)
        if not (np.isfinite(rate) and rate >= 0):
            raise ValueError(f"rate must be a finite decay rate >= 0 (1/s); got {self.rate!r}")
        object.__setattr__(self, "rate", rate)
        if not self.name:
            object.__setattr__(self, "name", f"decay {rate:g} 1/s")

    @property
    def hard(self) -> bool:
        return True


@dataclass(frozen=True)
class DampingGoal(Goal):
    """Every closed-loop pole the tuned blocks move has damping :math:`\\zeta =
    -\\mathrm{Re}\\,\\lambda/|\\lambda| \\ge` ``ratio`` (0 < ζ < 1): its oscillations fall to at
    most :math:`e^{-2\\pi\\zeta/\\sqrt{1-\\zeta^2}}` of their amplitude per period (ζ = 0.5:
    2.7 %; a step's overshoot of a pole pair at most :math:`e^{-\\pi\\zeta/\\sqrt{1-\\zeta^2}}`,
    16 %). The poles
    lie in the sector :math:`|\\arg(-\\lambda)| \\le \\arccos\\zeta`. A hard goal.

    Sampled blocks (period :math:`T`): the goal is on the discrete closed loop's movable poles
    :math:`z` read as :math:`s = \\ln(z)/T` (principal branch), whose damping does not depend
    on :math:`T`,

    .. math::

        \\zeta(z) = \\frac{-\\ln|z|}{\\sqrt{\\ln^2|z| + \\arg^2 z}} \\ge \\zeta

    (:func:`~hinfblocks.diagrams.tuning.sampled.sampled_damping`): the same decay per period
    of oscillation as a continuous pole of damping ζ. The engine imposes a cone on the
    bilinear map's poles and tightens it where a pole misses (the relation between the two,
    and the one case no cone reaches, a pole on the negative real axis:
    :func:`~hinfblocks.diagrams.tuning.sampled.tightened_damping`).

    Examples
    --------
    >>> DampingGoal(0.5).name
    'damping 0.5'
    """

    ratio: float
    name: str = ""

    def __post_init__(self):
        ratio = float(self.ratio)
        if not (np.isfinite(ratio) and 0.0 < ratio < 1.0):
            raise ValueError(f"ratio must be a damping ratio in (0, 1); got {self.ratio!r}")
        object.__setattr__(self, "ratio", ratio)
        if not self.name:
            object.__setattr__(self, "name", f"damping {ratio:g}")

    @property
    def hard(self) -> bool:
        return True


#: A passivity goal's default shortfall, relative to its reference impedance: |S| at the ends
#: of a strictly proper port is then (1 - 1e-3)/(1 + 1e-3) ≈ 1 - 2e-3, below the hard goals'
#: level 1 - 1e-4 (:data:`~hinfblocks.synthesis.structured.engine.HARD_LEVEL`).
DEFAULT_SHORTAGE = 1e-3


@dataclass(frozen=True)
class PassivityGoal(Goal):
    """The closed-loop port from ``source`` to ``target`` (square: a flow injected, the effort
    it meets, or the reverse) is passive: stable and :math:`T(j\\omega) + T(j\\omega)^H \\succeq 0`
    at every frequency. Stated through the scattering matrix of the port,

    .. math::

        S = (T - \\rho I)(T + \\rho I)^{-1}, \\qquad \\lVert S \\rVert_\\infty \\le 1
        \\iff T \\text{ positive real},

    ``reference`` :math:`\\rho > 0` a reference impedance in the port's units (target per
    source; any value gives the same condition, one near the port's scale conditions it
    best). :math:`S` is the port terminated by :math:`\\rho`: a loop of its own, which the tuner
    adds as a constraint plant. A hard goal.

    A port that vanishes or grows without bound at 0 or ∞ (a mass's admittance, any strictly
    proper port) has :math:`|S| \\to 1` there, which no hard bound kept strictly below 1 can
    meet: the goal is stated for :math:`T + \\delta I`, ``shortage`` :math:`\\delta \\ge 0`
    (default :math:`10^{-3}\\rho`), i.e. :math:`T + T^H \\succeq -2\\delta I`: passive up to a
    shortfall of δ in the port's units (δ = 0: exact, for ports that stay inside the circle).

    Sampled blocks (period :math:`T`): the port is the discrete map :math:`T_d(z)` from the
    source held over each period to the target's samples, and the goal is discrete passivity,
    :math:`T_d(e^{j\\theta}) + T_d(e^{j\\theta})^H \\succeq -2\\delta I` for every
    :math:`\\theta` (:math:`\\sum_k z_k^T w_k \\ge -\\delta \\sum_k |w_k|^2` from rest), through
    the discrete scattering on the unit circle. The bilinear map sends the circle onto the
    imaginary axis, so the bound carries over to the mapped loop exactly. A strictly proper
    port (a held force to a sampled velocity) is not passive near the Nyquist frequency
    whatever the gain: the hold's half-sample lag gives :math:`\\mathrm{Re}\\, T_d(-1) < 0`
    (:math:`-T/2` per unit of high-frequency gain for an integrator), so such a port needs a
    shortage of that order, or an effort read with a direct term (a series damper).

    Examples
    --------
    >>> PassivityGoal("force", "velocity", reference=2.0).name
    'passivity force -> velocity'
    """

    source: str
    target: str
    reference: float = 1.0
    shortage: float | None = None
    name: str = ""

    def __post_init__(self):
        _point_name(self.source, "source")
        _point_name(self.target, "target")
        reference = float(self.reference)
        if not (np.isfinite(reference) and reference > 0):
            raise ValueError(f"reference must be a positive finite impedance; got "
                             f"{self.reference!r}")
        object.__setattr__(self, "reference", reference)
        shortage = DEFAULT_SHORTAGE * reference if self.shortage is None else \
            float(self.shortage)
        if not (np.isfinite(shortage) and shortage >= 0):
            raise ValueError(f"shortage must be a finite value >= 0 in the port's units; got "
                             f"{self.shortage!r}")
        object.__setattr__(self, "shortage", shortage)
        if not self.name:
            object.__setattr__(self, "name", f"passivity {self.source} -> {self.target}")

    @property
    def hard(self) -> bool:
        return True


def scattering(system: StateSpace, reference: float) -> StateSpace:
    r"""The scattering :math:`S = (T - \rho I)(T + \rho I)^{-1}` of a square system
    :math:`T = (A, B, C, D)`: with :math:`M = (\rho I + D)^{-1}`,

    .. math::

        S = \left(A - B M C,\ B M,\ 2\rho M C,\ I - 2\rho M\right),

    the system terminated by :math:`\rho`
    (:func:`~hinfblocks.synthesis.systems.plant.terminate_port`).

    Examples
    --------
    >>> S = scattering(StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), 1.0)  # 1/(s + 1)
    >>> complex(S.evaluate(0.0)[0, 0])   # (1 - 1)/(1 + 1)
    0j
    """
    if system.n_inputs != system.n_outputs:
        raise ValueError(f"a port is square; this channel is {system.n_outputs}x"
                         f"{system.n_inputs}")
    port = GeneralizedPlant(system, [("w", system.n_inputs)], [("z", system.n_outputs)])
    return terminate_port(port, "w", "z", reference).system


def tracking_goal(reference: str, error: str, *, bandwidth: float,
                  steady_state_error: float = 0.01, peak_error: float = 2.0,
                  hard: bool = False, name: str = "") -> GainGoal:
    r"""The tracking error stays below a first-order profile,

    .. math::

        |T_{re}(j\omega)| \le e_{\max}(j\omega) = \left|\frac{j\omega + e_{ss}\,\omega_b}
        {j\omega / e_{pk} + \omega_b}\right|,

    :math:`e_{ss}` (``steady_state_error``, relative) at low frequency, rising past
    :math:`\omega_b` (``bandwidth``, rad/s: tracking within about :math:`1/\omega_b` s) to
    :math:`e_{pk}` (``peak_error`` > 1) far above it, where a strictly proper loop's error
    equals its reference (and, by Bode's integral, exceeds it somewhere): a :class:`GainGoal`
    from ``reference`` to ``error`` with the weight :math:`1/e_{\max}`, minimized (the default:
    its peak says by how much the profile is met or missed) or ``hard`` with bound 1.

    Examples
    --------
    >>> goal = tracking_goal("reference", "error", bandwidth=2.0, steady_state_error=0.01)
    >>> w = goal.weight.frequency_response([0.0, 1e9])[:, 0, 0].real   # 1/e_ss, then 1/e_pk
    >>> goal.hard, round(float(w[0]), 6), round(float(w[1]), 6)
    (False, 100.0, 0.5)
    """
    wb, ess, epk = float(bandwidth), float(steady_state_error), float(peak_error)
    if not (np.isfinite(wb) and wb > 0):
        raise ValueError(f"bandwidth must be a positive frequency in rad/s; got {bandwidth!r}")
    if not (np.isfinite(ess) and 0 < ess < 1):
        raise ValueError(f"steady_state_error must be in (0, 1) (relative); got "
                         f"{steady_state_error!r}")
    if not (np.isfinite(epk) and epk > 1):
        raise ValueError(f"peak_error must be above 1 (a strictly proper loop's error reaches "
                         f"its reference); got {peak_error!r}")
    weight = transfer_function_to_state_space([1.0 / epk, wb], [1.0, ess * wb])
    return GainGoal(reference, error, bound=1.0 if hard else None, weight=weight,
                    name=name or f"tracking {reference} -> {error}")


def effort_goal(source: str, control: str, *, bound: float, band=None, band_hz=None,
                name: str = "") -> GainGoal:
    """The control effort: the hard :class:`GainGoal` from ``source`` (a reference or a
    disturbance) to ``control``, a tuned block's output port (``"block.port"``) or any signal
    that drives the actuator, at most ``bound`` (control units per source unit) on the band.

    Examples
    --------
    >>> goal = effort_goal("d", "pid.u", bound=1.2)
    >>> goal.target, goal.bound, goal.name
    ('pid.u', 1.2, 'effort d -> pid.u')
    """
    return GainGoal(source, control, bound=bound, band=band, band_hz=band_hz,
                    name=name or f"effort {source} -> {control}")


def sensitivity_bound(gain_margin_db: float, phase_margin_deg: float) -> float:
    r"""The sensitivity peak :math:`M_s` that guarantees both margins.

    :math:`|S| \le M_s` gives a gain margin :math:`\ge M_s/(M_s - 1)` and a phase margin
    :math:`\ge 2\arcsin(1/(2M_s))`; the smaller of :math:`g/(g - 1)` (:math:`g` the gain
    margin, linear) and :math:`1/(2\sin(\varphi/2))` gives both.

    Examples
    --------
    >>> round(sensitivity_bound(6.0, 30.0), 4), round(sensitivity_bound(10.0, 45.0), 4)
    (1.9319, 1.3066)

    Margins that need :math:`M_s \le 1` (a phase margin of 60° or more) are refused: the
    sensitivity of a strictly proper loop is 1 at infinite frequency.
    """
    g = 10.0 ** (float(gain_margin_db) / 20.0)
    phi = np.deg2rad(float(phase_margin_deg))
    if not (np.isfinite(g) and g > 1):
        raise ValueError(f"gain_margin_db must be positive (dB); got {gain_margin_db!r}")
    if not (0 < phi < np.pi):
        raise ValueError(f"phase_margin_deg must be in (0, 180) degrees; got "
                         f"{phase_margin_deg!r}")
    bound = float(min(g / (g - 1.0), 1.0 / (2.0 * np.sin(phi / 2.0))))
    if bound <= 1.0 + 1e-9:  # 60 deg gives 1 up to rounding
        raise ValueError(f"{gain_margin_db:g} dB and {phase_margin_deg:g} deg need a sensitivity "
                         f"peak of {bound:.4g} <= 1, which no strictly proper loop has (|S| = 1 "
                         "at infinite frequency); ask a phase margin below 60 deg")
    return bound


@dataclass(frozen=True)
class MarginGoal(GainGoal):
    """Gain and phase margins at an analysis point (:func:`margin_goal` builds it): the hard
    sensitivity bound there, :attr:`bound` = :func:`sensitivity_bound`, and the margins asked
    (``gain_margin_db`` in dB, ``phase_margin_deg`` in degrees), which the tuner checks
    again on the loop opened at the point (:func:`~.linearize.loop_at`) after tuning.

    Sampled blocks (period :math:`T`): the sensitivity bound is a discrete gain goal from the
    point's injection, held like every input, to the point's samples, and the margins are
    those of the discrete loop :math:`L(z)` opened at the point with the opened signal held
    (:func:`~hinfblocks.diagrams.tuning.sampled.opened_at_point`), on the unit circle
    (frequencies in rad/s up to Nyquist): a gain :math:`k` or a phase :math:`e^{-j\\varphi}`
    inserted at the samples. Exact for a point on a sampled block's input (the block reads
    only its samples) or output (the signal there is held already) when no tuned block's
    output reaches a tuned block's input directly (with such a feedthrough, a one-sample
    delay, margin goals are refused on sampled loops); elsewhere it is the held-injection
    model of the hybrid loop. As :math:`T \\to 0` they tend to the continuous
    margins, the phase margin short of it by about the hold's half-sample lag
    :math:`\\omega_c T/2` rad (:math:`\\omega_c` the gain crossover)."""

    gain_margin_db: float = 6.0
    phase_margin_deg: float = 30.0


def margin_goal(point: str, *, gain_margin_db: float = 6.0, phase_margin_deg: float = 30.0,
                name: str = "") -> MarginGoal:
    """Gain and phase margins of the loop through an analysis point, with the other loops
    closed: the hard goal ``point -> point`` (the sensitivity there) with the bound
    :func:`sensitivity_bound` (a sufficient condition: margins at least these), a
    :class:`MarginGoal`. After tuning, the margins of the loop opened at the point are
    computed and reported (:attr:`~.tuner.GoalCheck.margins`); a single-channel point's must
    be at least these.

    Examples
    --------
    >>> margin_goal("speed_loop", gain_margin_db=6.0, phase_margin_deg=45.0).bound
    1.3065629648763766
    """
    bound = sensitivity_bound(gain_margin_db, phase_margin_deg)
    return MarginGoal(point, point, bound=bound,
                      name=name or f"margins at {point} ({gain_margin_db:g} dB, "
                                   f"{phase_margin_deg:g} deg)",
                      gain_margin_db=float(gain_margin_db),
                      phase_margin_deg=float(phase_margin_deg))
