"""Frequency ranges of the generalized KYP lemma: the one place that defines Φ and Ψ.

A range is the set :math:`\\Lambda(\\Phi, \\Psi) = \\{\\lambda :
[\\lambda; 1]^*\\Phi[\\lambda; 1] = 0,\\ [\\lambda; 1]^*\\Psi[\\lambda; 1] \\ge 0\\}`
(Iwasaki & Hara 2005, Table I; MATH.md). Continuous time, :math:`\\lambda = j\\omega`
and :math:`\\Phi = [0\\ 1; 1\\ 0]`; discrete time (sample time :math:`T`),
:math:`\\lambda = e^{j\\theta}` with :math:`\\theta = \\omega T` rad/sample and
:math:`\\Phi = [1\\ 0; 0\\ -1]`:

==========  ===========================  ==========================================
range        :math:`\\Psi` (continuous)     :math:`\\Psi` (discrete)
==========  ===========================  ==========================================
low          ``[-1 0; 0 ω_l²]``            ``[0 1; 1 -2cos ϑ_l]``
middle       ``[-1 jω_c; -jω_c -ω₁ω₂]``    ``[0 e^{jθ_c}; e^{-jθ_c} -2cos θ_w]``
high         ``[1 0; 0 -ω_h²]``            ``[0 -1; -1 2cos ϑ_h]``
full         (no Q)                        (no Q)
==========  ===========================  ==========================================

with :math:`\\omega_c = (\\omega_1+\\omega_2)/2`, :math:`\\theta_c = (\\theta_1+\\theta_2)/2`,
:math:`\\theta_w = (\\theta_2-\\theta_1)/2`; each form was checked by evaluating
:math:`[\\lambda;1]^*\\Psi[\\lambda;1]` (e.g. discrete low:
:math:`2\\cos\\theta - 2\\cos\\vartheta_l`).
A discrete range keeps its edges in rad/s together with :math:`T`, so a band
is stated once for both domains (:meth:`FrequencyRange.sampled`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RANGE_KINDS", "FrequencyRange"]

#: The four range kinds of the generalized KYP lemma (Iwasaki & Hara): |ω| ≤ ω_l,
#: ω₁ ≤ ω ≤ ω₂, |ω| ≥ ω_h, and every frequency.
RANGE_KINDS = ("low", "middle", "high", "full")


@dataclass(frozen=True)
class FrequencyRange:
    """A frequency range of the generalized KYP lemma, continuous or discrete time.

    Attributes
    ----------
    kind : {"low", "middle", "high", "full"}
    omega1 : float
        rad/s: :math:`\\omega_l` (low), :math:`\\omega_1` (middle),
        :math:`\\omega_h` (high); unused (0) for full.
    omega2 : float
        rad/s: :math:`\\omega_2` (middle only; ``inf`` otherwise).
    sample_time : float or None
        ``None``: continuous time. Otherwise the sample time :math:`T` in s of
        a discrete-time system, whose range is :math:`\\theta = \\omega T`
        rad/sample on the unit circle; every edge must lie below the Nyquist
        frequency :math:`\\pi/T`.
    """

    kind: str
    omega1: float = 0.0
    omega2: float = np.inf
    sample_time: float | None = None

    def __post_init__(self):
        if self.kind not in RANGE_KINDS:
            raise ValueError(f"kind must be one of {RANGE_KINDS}; got {self.kind!r}")
        w1, w2 = float(self.omega1), float(self.omega2)
        object.__setattr__(self, "omega1", w1)
        object.__setattr__(self, "omega2", w2)
        if self.kind in ("low", "high") and not (np.isfinite(w1) and w1 > 0):
            raise ValueError(f"a {self.kind} range needs a finite omega1 > 0 rad/s; got {w1}")
        if self.kind == "middle" and not (0 <= w1 < w2 < np.inf):
            raise ValueError(
                f"a middle range needs 0 <= omega1 < omega2 < inf rad/s; got ({w1}, {w2})"
            )
        if self.sample_time is None:
            return
        T = float(self.sample_time)
        if not (np.isfinite(T) and T > 0):
            raise ValueError(f"sample_time must be a positive number of seconds; got {T}")
        object.__setattr__(self, "sample_time", T)
        top = w2 if self.kind == "middle" else w1
        if self.kind != "full" and top * T >= np.pi:
            raise ValueError(
                f"the sample rate {1 / T:.6g} Hz must exceed twice the band edge "
                f"{top / (2 * np.pi):.6g} Hz (Nyquist: edge {top:.6g} rad/s < pi/T = "
                f"{np.pi / T:.6g} rad/s)"
            )

    @classmethod
    def low(cls, omega_l: float) -> FrequencyRange:
        """:math:`|\\omega| \\le \\omega_l` (rad/s)."""
        return cls("low", omega_l)

    @classmethod
    def middle(cls, omega1: float, omega2: float) -> FrequencyRange:
        """:math:`\\omega_1 \\le |\\omega| \\le \\omega_2` (rad/s; both signs for a real system)."""
        return cls("middle", omega1, omega2)

    @classmethod
    def high(cls, omega_h: float) -> FrequencyRange:
        """:math:`|\\omega| \\ge \\omega_h` (rad/s)."""
        return cls("high", omega_h)

    @classmethod
    def full(cls) -> FrequencyRange:
        """All frequencies (the bounded-real lemma)."""
        return cls("full")

    def sampled(self, sample_time: float) -> FrequencyRange:
        """The same band for a system sampled every ``sample_time`` s (:math:`\\theta = \\omega T`).

        A high range then ends at the Nyquist frequency, the full range is the
        whole unit circle. Raises ``ValueError`` when an edge is not below
        :math:`\\pi/T` (a rate below twice the band).
        """
        if self.discrete:
            raise ValueError(f"the range is already discrete (T = {self.sample_time} s)")
        return FrequencyRange(self.kind, self.omega1, self.omega2, sample_time)

    @property
    def discrete(self) -> bool:
        return self.sample_time is not None

    @property
    def nyquist(self) -> float:
        """:math:`\\pi/T` in rad/s (``inf`` in continuous time)."""
        return np.pi / self.sample_time if self.discrete else np.inf

    @property
    def band(self) -> tuple[float, float]:
        """``(lo, hi)`` in rad/s (a discrete range ends at the Nyquist frequency)."""
        return {
            "low": (0.0, self.omega1),
            "middle": (self.omega1, self.omega2),
            "high": (self.omega1, self.nyquist),
            "full": (0.0, self.nyquist),
        }[self.kind]

    @property
    def normalized_band(self) -> tuple[float, float]:
        """``(θ_lo, θ_hi)`` in rad/sample of a discrete range."""
        if not self.discrete:
            raise ValueError("a continuous-time range has no normalized (rad/sample) band")
        lo, hi = self.band
        return lo * self.sample_time, min(hi * self.sample_time, np.pi)

    @property
    def is_complex(self) -> bool:
        """True when the LMI needs complex Hermitian P, Q (the middle range)."""
        return self.kind == "middle"

    @property
    def has_q(self) -> bool:
        return self.kind != "full"

    def phi(self) -> np.ndarray:
        """:math:`\\Phi`: the imaginary axis (continuous) or the unit circle (discrete)."""
        if self.discrete:
            return np.array([[1.0, 0.0], [0.0, -1.0]], dtype=complex)
        return np.array([[0.0, 1.0], [1.0, 0.0]], dtype=complex)

    def psi(self) -> np.ndarray:
        """:math:`\\Psi` (zero for the full range)."""
        if self.kind == "full":
            return np.zeros((2, 2), dtype=complex)
        if self.discrete:
            t1, t2 = self.omega1 * self.sample_time, self.omega2 * self.sample_time
            if self.kind == "low":
                return np.array([[0.0, 1.0], [1.0, -2.0 * np.cos(t1)]], dtype=complex)
            if self.kind == "high":
                return np.array([[0.0, -1.0], [-1.0, 2.0 * np.cos(t1)]], dtype=complex)
            tc, tw = 0.5 * (t1 + t2), 0.5 * (t2 - t1)
            return np.array([[0.0, np.exp(1j * tc)], [np.exp(-1j * tc), -2.0 * np.cos(tw)]])
        w1, w2 = self.omega1, self.omega2
        if self.kind == "low":
            return np.array([[-1.0, 0.0], [0.0, w1**2]], dtype=complex)
        if self.kind == "high":
            return np.array([[1.0, 0.0], [0.0, -(w1**2)]], dtype=complex)
        wc = 0.5 * (w1 + w2)
        return np.array([[-1.0, 1j * wc], [-1j * wc, -w1 * w2]])

    def point(self, omega) -> np.ndarray:
        """:math:`\\lambda` at ω (rad/s): :math:`j\\omega`, or :math:`e^{j\\omega T}` (discrete).
        """
        omega = np.asarray(omega, float)
        return np.exp(1j * omega * self.sample_time) if self.discrete else 1j * omega

    def time_scaled(self, omega0: float) -> FrequencyRange:
        """The same range in the time unit ``1/omega0`` s (frequencies divided by ``omega0``).

        A discrete range is returned unchanged: θ = ωT does not depend on the time unit.
        """
        if self.kind == "full" or self.discrete:
            return self
        return FrequencyRange(self.kind, self.omega1 / omega0, self.omega2 / omega0)

    def reciprocal(self, c: float) -> FrequencyRange:
        """The image of the range under :math:`s \\mapsto c/s` (``c > 0`` in rad²/s²).

        :math:`\\nu = c/\\omega`: a low range becomes a high one and back, a middle
        range :math:`[\\omega_1, \\omega_2]` becomes :math:`[c/\\omega_2, c/\\omega_1]`
        (a high range when :math:`\\omega_1 = 0`), the full axis stays itself.
        Continuous time only.
        """
        if self.discrete:
            raise ValueError("the reciprocal map s -> c/s applies to continuous-time ranges")
        c = float(c)
        w1, w2 = self.omega1, self.omega2
        if self.kind == "low":
            return FrequencyRange.high(c / w1)
        if self.kind == "high":
            return FrequencyRange.low(c / w1)
        if self.kind == "middle":
            return FrequencyRange.high(c / w2) if w1 == 0 else FrequencyRange.middle(c / w2, c / w1)
        return self

    def describe(self) -> str:
        lo, hi = self.band
        text = f"{self.kind} range [{lo:.6g}, {hi:.6g}] rad/s"
        return text + (f" (discrete, T = {self.sample_time:.6g} s)" if self.discrete else "")
