"""Systems: LTI state space (continuous or discrete), generalized plants, norms, ranges.

Also the modes a static gain cannot move (fixed modes). Solver-independent:
everything here is NumPy/SciPy, and every verification of the package rests on it.

==============================  ================================================
module                          holds
==============================  ================================================
:mod:`.lti`                     :class:`StateSpace` (with its sample time ``dt``),
                                the one stability test :func:`is_stable`,
                                realizations and discretization
:mod:`.plant`                   :class:`GeneralizedPlant`, the two LFTs and port termination
:mod:`.scheduling`              :class:`SchedulingParameter` (declared ranges,
                                normalization) and :class:`ParameterChannel`
:mod:`.norms`                   sound peak gains (:func:`peak_gain`,
                                :func:`hinf_norm`) and the one frequency-grid
                                builder (:func:`frequency_grid`)
:mod:`.frequency_range`         :class:`FrequencyRange` (Φ, Ψ of the GKYP lemma)
:mod:`.fixed_modes`             the modes a static gain can and cannot move
:mod:`.interop`                 python-control, SciPy and Drake systems in and
                                out (:func:`state_space_from`, :func:`to_control`)
:mod:`.bilinear`                sampled plants on the continuous engine: the map
                                z = (1+s)/(1−s), warped bands, the decay disk
==============================  ================================================
"""

from . import bilinear, fixed_modes, frequency_range, interop, lti, norms, plant, scheduling
from .bilinear import *  # noqa: F403
from .fixed_modes import *  # noqa: F403
from .frequency_range import *  # noqa: F403
from .interop import *  # noqa: F403
from .lti import *  # noqa: F403
from .norms import *  # noqa: F403
from .plant import *  # noqa: F403
from .scheduling import *  # noqa: F403

__all__ = list(dict.fromkeys(
    name for module in (lti, plant, scheduling, norms, frequency_range, fixed_modes, interop,
                        bilinear)
    for name in module.__all__
))
