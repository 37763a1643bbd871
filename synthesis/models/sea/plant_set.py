"""Sets of SEA plants a robust design must cover: spring tolerance, G₁ pole perturbations, lists.

The spring scales both paths of the interaction torque, since
:math:`\\tau_h = K_s(\\varphi_m - \\varphi_h)`: a spring :math:`kK_s` gives
:math:`\\tau_h = -kK_s\\varphi_h + kG_1(s)\\,\\omega_d`
(:meth:`~hinfblocks.synthesis.sea_model.SeaParameters.scaled`); the desired
stiffness :math:`K_d` stays what the user asked for. The identified
:math:`G_1 = N_1/D_1` (eq. 30) has one real pole (-0.239) and one complex
pair (-40.7 ± 64.4j); a perturbation scales each *pole group* (a real pole,
or a pair, keeping it conjugate) by a factor in :math:`[1 - t_p, 1 + t_p]`
with :math:`N_1` and the leading coefficient kept (the zero and the
high-frequency gain stay; the DC gain moves with the poles).

:class:`SeaPlantSet` gives the *vertices* of the box
:math:`k \\in [1 - t_s, 1 + t_s]`, factors in :math:`[1 - t_p, 1 + t_p]`
(the design set, nominal first) and uniform random *samples* of it (the
independent check), or a user-given list of plants.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from ...inputs import is_real_number
from .model import SeaParameters

__all__ = ["PAIR_RTOL", "RECORD_FORMS", "Perturbation", "SeaPlantSet", "check_tolerance",
           "perturbed_parameters", "plant_from_record", "plants_from_records", "pole_groups"]

#: Two poles of G1 form one pair when they are complex conjugates to this relative accuracy.
PAIR_RTOL = 1e-9


def pole_groups(params: SeaParameters) -> list[np.ndarray]:
    """The poles of :math:`G_1`, grouped: each real pole alone, each conjugate pair together."""
    roots = np.roots(params.g1_denominator)
    groups, used = [], np.zeros(roots.size, bool)
    for i, root in enumerate(roots):
        if used[i]:
            continue
        used[i] = True
        if abs(root.imag) <= PAIR_RTOL * max(1.0, abs(root)):
            groups.append(np.array([root.real]))
            continue
        j = int(np.argmin(np.where(used, np.inf, np.abs(roots - np.conj(root)))))
        used[j] = True
        groups.append(np.array([root, roots[j]]))
    return groups


def perturbed_parameters(nominal: SeaParameters, spring_factor: float = 1.0,
                         pole_factors=None) -> SeaParameters:
    """``nominal`` with the spring scaled by ``spring_factor``, pole group i by ``pole_factors[i]``.
    """
    groups = pole_groups(nominal)
    factors = np.ones(len(groups)) if pole_factors is None else np.asarray(pole_factors, float)
    if factors.shape != (len(groups),):
        raise ValueError(f"pole_factors must have one factor per pole group ({len(groups)}: "
                         f"real poles and conjugate pairs of G1); got {factors.shape}")
    roots = np.concatenate([g * f for g, f in zip(groups, factors, strict=True)])
    leading = float(np.asarray(nominal.g1_denominator, float)[0])
    denominator = tuple(float(c) for c in leading * np.real(np.poly(roots)))
    params = SeaParameters(nominal.spring_stiffness, nominal.g1_numerator, denominator)
    return params.scaled(spring_factor)


#: The two forms of one plant in a plant list (``plants_from_records``): a spring factor on
#: the nominal actuator, or an explicit spring and G1.
RECORD_FORMS = (("spring_factor",), ("spring_stiffness", "g1_numerator", "g1_denominator"))


def _record_number(index: int, key: str, value) -> float:
    if not is_real_number(value):
        raise ValueError(f"plant {index}: {key!r} must be a number; got {value!r}")
    if not np.isfinite(value):
        raise ValueError(f"plant {index}: {key!r} must be finite; got {value!r}")
    return float(value)


def _record_coefficients(index: int, key: str, value) -> tuple[float, ...]:
    if not isinstance(value, list) or not value:
        raise ValueError(f"plant {index}: {key!r} must be a non-empty list of numbers "
                         f"(highest power first); got {value!r}")
    return tuple(_record_number(index, f"{key}[{i}]", c) for i, c in enumerate(value))


def plant_from_record(index: int, record, nominal: SeaParameters | None = None) -> SeaParameters:
    """One plant of a JSON plant list (:data:`RECORD_FORMS`), its types checked.

    ``{"spring_factor": k}`` is ``nominal`` with the spring scaled by k > 0
    (:meth:`~hinfblocks.synthesis.models.sea.model.SeaParameters.scaled`);
    ``{"spring_stiffness": K_s, "g1_numerator": [...], "g1_denominator": [...]}``
    an explicit actuator (N·m/rad; G1 coefficients highest power first).
    Anything else raises a ValueError naming the plant, the key and what came.
    """
    if not isinstance(record, dict):
        raise ValueError(f"plant {index} must be an object; got {record!r}")
    keys = tuple(sorted(record))
    if keys == RECORD_FORMS[0]:
        factor = _record_number(index, "spring_factor", record["spring_factor"])
        if factor <= 0:
            raise ValueError(f"plant {index}: 'spring_factor' must be > 0; got {factor:g}")
        return (nominal or SeaParameters()).scaled(factor)
    if keys == tuple(sorted(RECORD_FORMS[1])):
        return SeaParameters(
            _record_number(index, "spring_stiffness", record["spring_stiffness"]),
            _record_coefficients(index, "g1_numerator", record["g1_numerator"]),
            _record_coefficients(index, "g1_denominator", record["g1_denominator"]))
    raise ValueError(f"plant {index} needs either spring_factor, or spring_stiffness, "
                     f"g1_numerator and g1_denominator; got keys {sorted(record)}")


def plants_from_records(records, nominal: SeaParameters | None = None) -> list[SeaParameters]:
    """The plants of a JSON plant list (a list of :func:`plant_from_record` objects)."""
    if not isinstance(records, list):
        raise ValueError(f"expected a JSON list of plants; got {type(records).__name__}")
    return [plant_from_record(i, record, nominal) for i, record in enumerate(records)]


def check_tolerance(name: str, value: float) -> float:
    """A relative tolerance in [0, 1) (a factor 1 - tol must stay positive)."""
    tol = float(value)
    if not (np.isfinite(tol) and 0.0 <= tol < 1.0):
        raise ValueError(f"{name} must be a relative tolerance in [0, 1); got {value}")
    return tol


@dataclass(frozen=True)
class Perturbation:
    """One member of a plant set: spring factor k and one factor per G₁ pole group."""

    spring_factor: float
    pole_factors: tuple[float, ...]

    def summary(self) -> dict:
        return {"spring_factor": self.spring_factor, "pole_factors": list(self.pole_factors)}


@dataclass(frozen=True)
class SeaPlantSet:
    """A set of SEA plants: a tolerance box around ``nominal``, or an explicit list.

    Attributes
    ----------
    spring_tolerance : float
        :math:`t_s \\in [0, 1)`: springs :math:`kK_s`, :math:`|k - 1| \\le t_s`.
    pole_tolerance : float
        :math:`t_p \\in [0, 1)`: every pole group of :math:`G_1` scaled by a
        factor within :math:`1 \\pm t_p`.
    plants : tuple of SeaParameters
        A user-given list instead of the box (then both tolerances must be 0).
    nominal : SeaParameters
    """

    spring_tolerance: float = 0.0
    pole_tolerance: float = 0.0
    plants: tuple[SeaParameters, ...] = ()
    nominal: SeaParameters = field(default_factory=SeaParameters)

    def __post_init__(self):
        object.__setattr__(self, "spring_tolerance",
                           check_tolerance("spring_tolerance", self.spring_tolerance))
        object.__setattr__(self, "pole_tolerance",
                           check_tolerance("pole_tolerance", self.pole_tolerance))
        object.__setattr__(self, "plants", tuple(self.plants))
        for index, params in enumerate(self.plants):
            if not isinstance(params, SeaParameters):
                raise TypeError(f"plant {index} of the list must be SeaParameters; got "
                                f"{type(params).__name__}")
        if self.plants and (self.spring_tolerance or self.pole_tolerance):
            raise ValueError("give either a plant list or tolerances, not both")
        orders = {len(np.trim_zeros(np.asarray(p.g1_denominator, float), "f"))
                  for p in (self.nominal, *self.plants)}
        if len(orders) > 1:
            raise ValueError(
                "the plant set is inconsistent: G1 denominators of different degrees "
                f"{sorted(o - 1 for o in orders)} (every plant needs the same structure)"
            )

    @classmethod
    def from_list(cls, plants, nominal: SeaParameters | None = None) -> SeaPlantSet:
        """An explicit plant list; the nominal plant is the first entry unless given."""
        plants = tuple(plants)
        if not plants:
            raise ValueError("the plant set is empty: give at least one plant")
        return cls(plants=plants, nominal=nominal or plants[0])

    @property
    def is_box(self) -> bool:
        return not self.plants

    def _axes(self) -> list[float]:
        return [self.spring_tolerance] + [self.pole_tolerance] * len(pole_groups(self.nominal))

    def perturbations(self, kind: str, n: int = 0, seed: int = 0) -> list[Perturbation]:
        """``"vertices"`` (nominal first, then every corner of the box) or ``"sample"`` (n random).
        """
        if not self.is_box:
            raise ValueError("a plant list has no tolerance box; use parameters()")
        tolerances = self._axes()
        if kind == "vertices":
            corners = itertools.product(*[(1 - t, 1 + t) if t else (1.0,) for t in tolerances])
            points = [tuple(1.0 for _ in tolerances)]
            points += [c for c in corners if c != points[0]]
        elif kind == "sample":
            if n < 1:
                raise ValueError(f"a sample needs n >= 1 plants; got {n}")
            rng = np.random.default_rng(seed)
            points = [tuple(rng.uniform(1 - t, 1 + t) for t in tolerances) for _ in range(n)]
        else:
            raise ValueError(f"kind must be 'vertices' or 'sample'; got {kind!r}")
        return [Perturbation(float(p[0]), tuple(float(f) for f in p[1:])) for p in points]

    def parameters(self, kind: str = "vertices", n: int = 0, seed: int = 0
                   ) -> list[SeaParameters]:
        """The plants: the list, or the box's vertices / a random sample."""
        if not self.is_box:
            return list(self.plants)
        return [perturbed_parameters(self.nominal, p.spring_factor, p.pole_factors)
                for p in self.perturbations(kind, n, seed)]

    def describe(self) -> str:
        if not self.is_box:
            return f"{len(self.plants)} listed plants"
        return (f"spring k in 1 ± {self.spring_tolerance:g}, G1 pole groups scaled by "
                f"1 ± {self.pole_tolerance:g}")
