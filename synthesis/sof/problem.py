"""Static output-feedback specifications on a generalized plant in standard form (8).

::

    ẋ = A x + B_w w + B_u u,    z_k = C_k x + D_kw w + D_ku u,    y = C_y x + D_yw w,

closed by :math:`u = K y` (eqs. 9-11 of the SEA paper). A specification is a
list of frequency-domain gain bounds, one of which is the *objective* (its
bound is the :math:`\\gamma` the synthesis minimizes or relaxes), and a decay
margin on the closed-loop poles the gain can move.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..errors import SynthesisError
from ..lmi.gkyp import FrequencyRange
from ..systems.fixed_modes import movable_part
from ..systems.lti import StateSpace, is_stable
from ..systems.plant import GeneralizedPlant

__all__ = ["GainBound", "DecayMargin", "PassivityBound", "Channel", "SofProblem",
           "DEFAULT_DECAY_RTOL", "DEFAULT_MIN_MARGIN"]


def _names(value) -> tuple[str, ...]:
    names = (value,) if isinstance(value, str) else tuple(value)
    if not names or not all(isinstance(n, str) and n for n in names):
        raise ValueError(f"signal names must be non-empty strings; got {value!r}")
    return names


def _normalize_channel(spec) -> None:
    """Names as tuples and a FrequencyRange check, shared by the bound specifications."""
    object.__setattr__(spec, "output", _names(spec.output))
    object.__setattr__(spec, "input", _names(spec.input))
    if not isinstance(spec.range, FrequencyRange):
        raise TypeError(f"range must be a FrequencyRange; got {type(spec.range).__name__}")


@dataclass(frozen=True)
class GainBound:
    """:math:`\\sigma_{\\max}(T_{z w}(j\\omega)) \\le \\gamma` for ω in ``range``.

    Attributes
    ----------
    output, input : str or tuple of str
        Performance output and exogenous input signal names of the plant.
    range : FrequencyRange
    bound : float or None
        :math:`\\gamma` (same units as the channel). ``None`` only for an
        objective whose starting level the synthesis chooses.
    label : str
        A name for messages and reports (e.g. ``"gamma_e"``).
    """

    output: tuple[str, ...]
    input: tuple[str, ...]
    range: FrequencyRange
    bound: float | None = None
    label: str = ""

    def __post_init__(self):
        _normalize_channel(self)
        if self.bound is not None:
            bound = float(self.bound)
            if not (np.isfinite(bound) and bound > 0):
                raise ValueError(f"bound {self.name} must be a positive finite gain; got {bound}")
            object.__setattr__(self, "bound", bound)

    @property
    def name(self) -> str:
        return self.label or f"|T[{','.join(self.output)}<-{','.join(self.input)}]|"

    def time_scaled(self, omega0: float) -> GainBound:
        return GainBound(self.output, self.input, self.range.time_scaled(omega0), self.bound,
                         self.label)

    def with_bound(self, bound: float) -> GainBound:
        return GainBound(self.output, self.input, self.range, bound, self.label)

    def describe(self) -> str:
        level = "?" if self.bound is None else f"{self.bound:.6g}"
        return f"{self.name} <= {level} on the {self.range.describe()}"


#: The decay margin of a problem that states none, as a fraction of the plant's
#: fastest mode (:meth:`SofProblem.natural_frequency`): every pole the gain moves
#: then decays at least 1/1000 as fast as the plant's fastest mode. With no margin
#: at all the refinement pushes poles to the stability floor (issue 10: spectral
#: abscissas of -8e-7 on O(1) plants, destabilized by rounding the gain); 1e-3 is
#: mild enough that it rarely costs peak level (the SEA designs' stated 0.5 rad/s is
#: 6e-3 of their fastest mode) and keeps every moved pole visibly off the axis.
DEFAULT_DECAY_RTOL = 1e-3
#: The smallest relative perturbation margin
#: (:attr:`~hinfblocks.synthesis.sof.margins.PerturbationMargin.joint`) a design
#: must keep when the problem states none: the loop then stays stable when the gain
#: and the loop's state matrix are both perturbed by up to 1e-6 of their norms. That
#: is 200 times the rounding of a gain printed to 8 significant digits, and far below
#: what a usable design keeps (the SEA design at 0.6 K_s: 2.8e-4); it rejects gains
#: like those of issue 10 that a 1e-12 relative perturbation destabilized.
DEFAULT_MIN_MARGIN = 1e-6


@dataclass(frozen=True)
class DecayMargin:
    """Every closed-loop pole the gain can move has real part <= -sigma (rad/s).

    Attributes
    ----------
    sigma : float or None
        The margin in rad/s (>= 0; 0 asks for stability only, with the
        strictness margin of the LMIs). ``None``: not stated; the problem
        then uses :data:`DEFAULT_DECAY_RTOL` times its plant's fastest mode
        (and ``stated`` becomes False).
    plant : GeneralizedPlant or None
        The loop ``u -> y`` the margin applies to (signals named like the
        synthesis plant's control and measurement). ``None``: the minimal
        part of the synthesis plant's ``u -> y`` (its fixed modes, which no
        static gain moves, are excluded and only required to be stable).
    stated : bool
        Whether ``sigma`` was asked for (False: the problem's default).
    """

    sigma: float | None = None
    plant: GeneralizedPlant | None = None
    stated: bool = True

    def __post_init__(self):
        if self.sigma is None:
            object.__setattr__(self, "stated", False)
            return
        sigma = float(self.sigma)
        if not (np.isfinite(sigma) and sigma >= 0):
            raise ValueError(f"decay margin sigma must be finite and >= 0 rad/s; got {self.sigma}")
        object.__setattr__(self, "sigma", sigma)


@dataclass(frozen=True)
class PassivityBound:
    """The port ``input -> output`` is passive on ``range``: its velocity impedance is PR.

    For a port whose closed-loop map :math:`T(s)` takes a displacement (e.g.
    the handle angle :math:`\\varphi_h`, rad) to the effort against it (e.g.
    :math:`-\\tau_h`, N·m), the velocity impedance is :math:`\\hat Z = T/s` and

    .. math::

        \\hat Z(s) = \\frac{T(0)}{s} + \\hat Z_0(s), \\qquad
        \\hat Z_0(s) = \\frac{T(s) - T(0)}{s},

    so :math:`\\hat Z` is positive real on the range when :math:`T(0) \\ge 0` and
    :math:`\\operatorname{Re}\\hat Z_0(j\\omega) > 0` there (see
    :mod:`~hinfblocks.synthesis.lmi.passivity`). SISO ports, continuous time.

    Attributes
    ----------
    output, input : str
        Signal names of the effort (performance output) and the displacement
        (exogenous input).
    range : FrequencyRange
        The band (low range) or all frequencies (full range).
    label : str
    """

    output: tuple[str, ...]
    input: tuple[str, ...]
    range: FrequencyRange
    label: str = ""

    def __post_init__(self):
        _normalize_channel(self)
        if self.range.discrete or self.range.kind not in ("low", "full"):
            raise ValueError(
                "a passivity bound needs a continuous low range (the band) or the full axis; "
                f"got a {self.range.describe()}"
            )

    @property
    def name(self) -> str:
        return self.label or f"passive[{','.join(self.output)}<-{','.join(self.input)}]"

    def describe(self) -> str:
        where = "all frequencies" if self.range.kind == "full" else f"the {self.range.describe()}"
        return f"{self.name}: the velocity impedance is positive real on {where}"


@dataclass(frozen=True)
class Channel:
    """The matrices of one bound's channel, taken from the plant by name."""

    bound: GainBound
    Bw: np.ndarray
    Cz: np.ndarray
    Dzw: np.ndarray
    Dzu: np.ndarray
    Dyw: np.ndarray
    w_columns: np.ndarray


@dataclass(frozen=True)
class SofProblem:
    """A static output-feedback problem ``u = K y`` on a generalized plant.

    Parameters
    ----------
    plant : GeneralizedPlant
        Standard form (8): no feedthrough from ``control`` to ``measured``.
    objective : GainBound
        The bound whose level :math:`\\gamma` is minimized (refinement) or
        relaxed (the paper's step 3).
    constraints : tuple of GainBound
        Further bounds with fixed levels (e.g. the control effort (4), a
        high-frequency cap on :math:`|T_{we}|`).
    decay : DecayMargin
        For a discrete-time problem the margin :math:`\\sigma` (rad/s) means
        the disk :math:`|\\lambda| \\le e^{-\\sigma T}`.
    measured, control : str
        Signal names of ``y`` and ``u``.
    passivity : tuple of PassivityBound
        Ports that must be passive; enforced by the refinement
        (:func:`~hinfblocks.synthesis.sof.refine.refined_synthesis`) and
        certified by :func:`~hinfblocks.synthesis.lmi.passivity.certify_passivity`.
    min_margin : float or None
        The smallest relative perturbation margin
        (:attr:`~hinfblocks.synthesis.sof.margins.PerturbationMargin.joint`)
        a returned gain must keep: a gain below it fails verification (the
        heuristic then relaxes on, the refinement rejects the step). ``None``:
        not stated, :data:`DEFAULT_MIN_MARGIN`; ``0`` asks for none.
    max_gain : float or None
        Cap on :math:`\\|K\\|_2` (the largest singular value, in the units of
        ``u`` per unit of ``y``): a constraint of the refinement and a check
        of the verification. ``None`` (default): no cap; the units of a gain
        differ from problem to problem, so no default fits all (the
        refinement's spectral cap already bounds how fast the loop may get).

    A problem whose bounds have discrete ranges (all with one sample time
    :math:`T`) is a discrete-time problem: ``plant`` is then the sampled plant
    :math:`x_{k+1} = Ax_k + B_ww_k + B_uu_k`.
    """

    plant: GeneralizedPlant
    objective: GainBound
    constraints: tuple[GainBound, ...] = ()
    decay: DecayMargin = field(default_factory=DecayMargin)
    measured: str = "y"
    control: str = "u"
    passivity: tuple[PassivityBound, ...] = ()
    min_margin: float | None = None
    max_gain: float | None = None

    def __post_init__(self):
        if not isinstance(self.plant, GeneralizedPlant):
            raise TypeError(f"plant must be a GeneralizedPlant; got {type(self.plant).__name__} "
                            "(GeneralizedPlant.from_system or .from_matrices builds one)")
        if not isinstance(self.objective, GainBound):
            raise TypeError(f"objective must be a GainBound; got {type(self.objective).__name__} "
                            "(sof_problem takes signal names)")
        object.__setattr__(self, "constraints", tuple(self.constraints))
        object.__setattr__(self, "passivity", tuple(self.passivity))
        self._check_options()
        for bound in self.constraints:
            if bound.bound is None:
                raise ValueError(f"constraint {bound.name} needs a bound; got None")
        times = {bound.range.sample_time for bound in self.bounds}
        if len(times) > 1:
            raise ValueError(
                "every bound of a problem must be in one domain (all continuous, or all discrete "
                f"with one sample time); got sample times {sorted(times, key=str)}"
            )
        if self.plant.system.discrete and times != {self.plant.system.dt}:
            raise ValueError(
                f"the plant is sampled every {self.plant.system.dt} s but the bounds' ranges have "
                f"sample times {sorted(times, key=str)}: state them with range.sampled(dt)"
            )
        if self.passivity and self.sample_time is not None:
            raise ValueError("passivity bounds are stated for continuous-time problems; "
                             f"this one is sampled every {self.sample_time} s")
        self._check_signals()
        decay = self.decay if self.decay is not None else DecayMargin()
        if decay.sigma is None:
            decay = DecayMargin(DEFAULT_DECAY_RTOL * self.natural_frequency(), decay.plant,
                                stated=False)
        object.__setattr__(self, "decay", decay)

    def _check_signals(self):
        """Standard form (8), and every bound's signals present and not ``y`` or ``u``."""
        plant = self.plant
        plant.size(self.measured)
        plant.size(self.control)
        Dyu = plant.D(self.measured, self.control)
        if np.any(Dyu != 0):
            raise ValueError(
                f"the plant must be in standard form (8) with D[{self.measured!r},"
                f"{self.control!r}] = 0; got {Dyu.tolist()} (sof_synthesis designs such a plant "
                "by loop shifting)"
            )
        for bound in self.bounds:
            for name in bound.output:
                if name == self.measured:
                    raise ValueError(f"bound {bound.name} uses the measurement {name!r} as output")
                plant.output_slice(name)
            for name in bound.input:
                if name == self.control:
                    raise ValueError(f"bound {bound.name} uses the control {name!r} as input")
                plant.input_slice(name)
        for port in self.passivity:
            sizes = (sum(plant.size(n) for n in port.output),
                     sum(plant.size(n) for n in port.input))
            if sizes != (1, 1):
                raise ValueError(f"passivity bound {port.name} needs a SISO port; got {sizes}")
            if self.measured in port.output or self.control in port.input:
                raise ValueError(f"passivity bound {port.name} uses the measurement or control")

    def _check_options(self):
        for name in ("min_margin", "max_gain"):
            value = getattr(self, name)
            if value is None:
                continue
            value = float(value)
            if not (np.isfinite(value) and value >= 0) or (name == "max_gain" and value == 0):
                raise ValueError(f"{name} must be a finite number >= 0 (max_gain > 0) or None; "
                                 f"got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)

    @property
    def required_margin(self) -> float:
        """:attr:`min_margin`, or :data:`DEFAULT_MIN_MARGIN` when the problem states none."""
        return DEFAULT_MIN_MARGIN if self.min_margin is None else self.min_margin

    @property
    def sample_time(self) -> float | None:
        """The sample time of a discrete-time problem in s (``None``: continuous time).

        The plant's ``dt``; for a plant given by its discrete matrices without
        one, the bounds' (a plant with ``dt`` must agree with them).
        """
        return self.plant.system.dt or self.objective.range.sample_time

    @property
    def discrete(self) -> bool:
        return self.sample_time is not None

    def without_passivity(self) -> SofProblem:
        """The same problem without its passivity bounds (the heuristic's LMIs have none)."""
        return dataclasses.replace(self, passivity=())

    def with_passivity(self, ports) -> SofProblem:
        """The same problem with the passivity bounds ``ports`` instead of its own."""
        return dataclasses.replace(self, passivity=tuple(ports))

    @property
    def bounds(self) -> tuple[GainBound, ...]:
        """The objective first, then the constraints."""
        return (self.objective, *self.constraints)

    def with_objective_bound(self, gamma: float) -> SofProblem:
        """The same problem with the objective's level set to ``gamma``."""
        return dataclasses.replace(self, objective=self.objective.with_bound(gamma))

    def time_scaled(self, omega0: float) -> SofProblem:
        """The same problem in the time unit ``1/omega0`` s; static gains are unchanged.

        :math:`(A, B) \\to (A, B)/\\omega_0`, frequencies and the decay margin
        divided by :math:`\\omega_0`: :math:`G(s)` becomes :math:`G(\\omega_0 \\tilde s)`,
        so every bound holds for one problem iff it holds for the other, and
        :math:`A + B_u K C_y` scales by :math:`1/\\omega_0`. A discrete-time
        problem is returned unchanged (its time unit is the sample).
        """
        omega0 = float(omega0)
        if not (np.isfinite(omega0) and omega0 > 0):
            raise ValueError(f"omega0 must be a positive finite rad/s; got {omega0}")
        if self.discrete:
            return self

        def scale(plant):
            s = plant.system
            return GeneralizedPlant(StateSpace(s.A / omega0, s.B / omega0, s.C, s.D),
                                    plant.inputs, plant.outputs, plant.state_names)

        decay_plant = None if self.decay.plant is None else scale(self.decay.plant)
        passivity = tuple(PassivityBound(p.output, p.input, p.range.time_scaled(omega0), p.label)
                          for p in self.passivity)
        decay = dataclasses.replace(self.decay, sigma=self.decay.sigma / omega0,
                                    plant=decay_plant)
        return dataclasses.replace(
            self, plant=scale(self.plant), objective=self.objective.time_scaled(omega0),
            constraints=tuple(c.time_scaled(omega0) for c in self.constraints), decay=decay,
            passivity=passivity)

    def input_scaled(self, c: float) -> SofProblem:
        """The same problem with the exogenous inputs ``w = c w̃``: every level scales by ``c``.

        :math:`B_w, D_{zw}, D_{yw}` are multiplied by ``c``, so
        :math:`T_{z\\tilde w} = c\\,T_{zw}` and each bound :math:`\\gamma_k` becomes
        :math:`c\\gamma_k`; static gains are unchanged.
        """
        c = float(c)
        if not (np.isfinite(c) and c > 0):
            raise ValueError(f"input scale must be positive and finite; got {c}")
        exo = set(self.exogenous)
        s = self.plant.system
        cols = np.concatenate([np.arange(s.n_inputs)[self.plant.input_slice(name)]
                               for name, _ in self.plant.inputs if name in exo])
        B, D = s.B.copy(), s.D.copy()
        B[:, cols] *= c
        D[:, cols] *= c
        plant = GeneralizedPlant(StateSpace(s.A, B, s.C, D), self.plant.inputs,
                                 self.plant.outputs, self.plant.state_names)

        def level(bound):
            return bound if bound.bound is None else bound.with_bound(bound.bound * c)

        return dataclasses.replace(self, plant=plant, objective=level(self.objective),
                                   constraints=tuple(level(b) for b in self.constraints))

    def exogenous_scale(self) -> float:
        """``||[B_w; D_zw; D_yw]||_2`` of the exogenous inputs the bounds use."""
        exo = list(self.exogenous)
        s = self.plant.system
        cols = np.concatenate([np.arange(s.n_inputs)[self.plant.input_slice(n)] for n in exo])
        return float(np.linalg.norm(np.vstack([s.B[:, cols], s.D[:, cols]]), 2))

    def natural_frequency(self) -> float:
        """The modulus of the plant's fastest mode (rad/s; 1 for a plant whose modes are all 0).

        Discrete time: of the continuous-equivalent mode :math:`\\log(\\lambda)/T`.
        """
        eig = np.linalg.eigvals(self.plant.A) if self.plant.n_states else np.zeros(0)
        if self.discrete and eig.size:
            with np.errstate(divide="ignore"):
                eig = np.log(eig.astype(complex)) / self.sample_time
            eig = eig[np.isfinite(eig)]
        eig = np.abs(eig)
        top = float(eig.max()) if eig.size else 0.0
        return top if top > 0 else 1.0

    # -- derived data -----------------------------------------------------------------
    @property
    def exogenous(self) -> tuple[str, ...]:
        """Exogenous input groups used by any bound, in plant order."""
        used = {name for bound in self.bounds for name in bound.input}
        return tuple(name for name, _ in self.plant.inputs if name in used)

    def channels(self) -> tuple[Channel, ...]:
        plant, exo = self.plant, self.exogenous
        offsets, start = {}, 0
        for name in exo:
            offsets[name] = np.arange(start, start + plant.size(name))
            start += plant.size(name)
        result = []
        for bound in self.bounds:
            cols = np.concatenate([offsets[name] for name in bound.input])
            result.append(Channel(
                bound,
                plant.B(*bound.input),
                plant.C(*bound.output),
                plant.D(list(bound.output), list(bound.input)),
                plant.D(list(bound.output), self.control),
                plant.D(self.measured, list(bound.input)),
                cols,
            ))
        return tuple(result)

    @property
    def Bu(self) -> np.ndarray:
        return self.plant.B(self.control)

    @property
    def Cy(self) -> np.ndarray:
        return self.plant.C(self.measured)

    @property
    def Dyw(self) -> np.ndarray:
        return self.plant.D(self.measured, list(self.exogenous))

    def _movable_part(self):
        """:func:`movable_part` of ``u -> y``; for a sampled plant, of :math:`(A - I)/T`.

        A sampled plant's :math:`A = e^{A_cT}` is :math:`I + O(T)`: its Krylov
        vectors barely differ, and the rank decisions of the staircase lose the
        structure (at 2 kHz the SEA weight's unobservable mode came out
        observable). :math:`(A - I)/T \\approx A_c` has the same controllable
        and observable subspaces and the continuous plant's scaling; the
        minimal part is then taken of :math:`A` itself.
        """
        if not self.discrete:
            return movable_part(self.plant.A, self.Bu, self.Cy)
        T = self.sample_time
        A = self.plant.A
        _, basis, fixed = movable_part((A - np.eye(A.shape[0])) / T, self.Bu, self.Cy)
        minimal = StateSpace(basis.T @ A @ basis, basis.T @ self.Bu, self.Cy @ basis,
                             np.zeros((self.Cy.shape[0], self.Bu.shape[1])))
        return minimal, basis, 1.0 + T * fixed

    def decay_loop(self) -> tuple[StateSpace, np.ndarray]:
        """``(loop, fixed_modes)``: the ``u -> y`` system the decay margin applies to.

        Raises :class:`SynthesisError` if a fixed mode is unstable (no static
        gain can stabilize the plant).
        """
        if self.decay.plant is not None:
            loop_plant = self.decay.plant
            loop = StateSpace(loop_plant.A, loop_plant.B(self.control),
                              loop_plant.C(self.measured), np.zeros((
                                  loop_plant.size(self.measured), loop_plant.size(self.control))))
            if (loop.n_outputs, loop.n_inputs) != (self.plant.size(self.measured),
                                                   self.plant.size(self.control)):
                raise ValueError(
                    f"the decay plant's {self.control!r} -> {self.measured!r} has shape "
                    f"{loop.n_outputs}x{loop.n_inputs}; the synthesis plant's is "
                    f"{self.plant.size(self.measured)}x{self.plant.size(self.control)}"
                )
            _, _, fixed = self._movable_part()
        else:
            loop, _, fixed = self._movable_part()
        if not is_stable(fixed, self.sample_time):
            unstable = [f for f in fixed if not is_stable([f], self.sample_time)]
            raise SynthesisError(
                f"the plant has fixed modes {np.round(unstable, 6)} "
                f"that no static gain {self.measured!r} -> {self.control!r} moves, and they are "
                "not stable: measure or actuate more signals"
            )
        return loop, fixed
