"""Conversions between this package's systems and python-control, SciPy and Drake objects.

Systems come in through :func:`state_space_from` (also ``StateSpace.from_system``) and
plants through :func:`plant_from_system` / :func:`plant_from_matrices` (also
``GeneralizedPlant.from_system`` / ``from_matrices``); they go out through
:func:`to_control` and :func:`to_scipy` (``StateSpace.to_control()``, ``.to_scipy()``;
``to_drake`` lives in :mod:`hinfblocks.blocks.interop`, since this engine never imports
Drake). Recognized:

===============================  ==========================================================
object                           how
===============================  ==========================================================
python-control ``StateSpace``,   by its module (``control``); a transfer function is
``TransferFunction``             realized by python-control (``control.ss``, minimal)
SciPy ``StateSpace``,            ``isinstance`` of ``scipy.signal.lti`` / ``dlti``;
``TransferFunction``,            realized by ``to_ss()``
``ZerosPolesGain``, ``lti``,
``dlti``
Drake ``LinearSystem``           duck typing: callable ``A()``, ``B()``, ``C()``, ``D()``,
                                 ``time_period()`` (an ``AffineSystem`` only with
                                 ``f0 = 0``, ``y0 = 0``)
===============================  ==========================================================

Sample times: python-control's ``dt = 0`` and ``None`` (unspecified) and SciPy's
continuous systems are continuous time (``dt = None`` here); a positive ``dt`` (s), or
Drake's positive ``time_period()``, is discrete time. A discrete system without a sample
time (``dt = True``) is refused: this package's discrete systems always carry one.

SISO transfer functions for the models' own parameters go through
:func:`siso_coefficients`: a python-control ``TransferFunction`` (``num``/``den`` nested
lists, ``dt``), a SciPy ``TransferFunction`` or ``lti`` (``num``, ``den`` arrays, ``dt``),
or a plain ``(numerator, denominator)`` pair of coefficient sequences, highest power first.

None of python-control, SciPy's ``signal`` or Drake is imported unless an object of that
library is converted (or a conversion to it is asked for).
"""

from __future__ import annotations

import numpy as np

from ..inputs import is_integer
from .lti import StateSpace, as_matrix
from .plant import GeneralizedPlant

__all__ = [
    "NotSisoError", "SYSTEM_KINDS", "foreign_system_name", "plant_from_matrices",
    "plant_from_system", "siso_coefficients", "state_space_from", "to_control", "to_scipy",
]

#: What :func:`state_space_from` accepts, for error messages.
SYSTEM_KINDS = ("a hinfblocks StateSpace, a python-control StateSpace or TransferFunction, a "
                "SciPy lti/dlti (StateSpace, TransferFunction, ZerosPolesGain) or a Drake "
                "LinearSystem")

_DRAKE_METHODS = ("A", "B", "C", "D", "time_period")


class NotSisoError(TypeError, ValueError):
    """A multi-input or multi-output system where a SISO transfer function is needed.

    Both a ``TypeError`` (the wrong kind of system) and, as before, a ``ValueError``.
    """


def _is_drake_linear(value) -> bool:
    return all(callable(getattr(value, name, None)) for name in _DRAKE_METHODS)


def _is_scipy_lti(value) -> bool:
    if not type(value).__module__.startswith("scipy."):
        return False
    from scipy import signal

    return isinstance(value, (signal.lti, signal.dlti))


def foreign_system_name(value) -> str | None:
    """``"python-control StateSpace"``, ``"SciPy TransferFunctionContinuous"``, ... or ``None``.

    The library and class of a system object of python-control, SciPy or Drake (recognized
    as in :func:`state_space_from`); ``None`` for anything else.
    """
    kind = type(value).__name__
    if type(value).__module__.split(".")[0] == "control":
        return f"python-control {kind}"
    if _is_scipy_lti(value):
        return f"SciPy {kind}"
    if _is_drake_linear(value):
        return f"Drake {kind}"
    return None


def _sample_time(dt, source: str) -> float | None:
    """A foreign ``dt`` (0/None/False: continuous; True: unspecified; > 0: s) as ours."""
    if dt is None or dt is False or (not isinstance(dt, bool) and dt == 0):
        return None
    if dt is True:
        raise ValueError(f"the {source} is discrete time with no sample time (dt = True): give "
                         "it its sample time in s")
    return float(dt)


def _from_control(system) -> StateSpace:
    import control

    if isinstance(system, control.TransferFunction):
        try:
            system = control.ss(system)
        except NotImplementedError as error:  # a MIMO realization needs slycot
            raise ValueError(f"python-control cannot realize this {system.noutputs}x"
                             f"{system.ninputs} transfer function here ({error}); install "
                             "slycot, or give a StateSpace") from error
    if not isinstance(system, control.StateSpace):
        raise TypeError(f"expected a python-control StateSpace or TransferFunction; got a "
                        f"python-control {type(system).__name__}")
    return StateSpace(system.A, system.B, system.C, system.D,
                      _sample_time(system.dt, "python-control system"))


def _from_scipy(system) -> StateSpace:
    realization = system.to_ss()
    return StateSpace(realization.A, realization.B, realization.C, realization.D,
                      _sample_time(system.dt, f"SciPy {type(system).__name__}"))


def _from_drake(system) -> StateSpace:
    for offset in ("f0", "y0"):
        value = getattr(system, offset, None)
        if callable(value) and np.any(np.asarray(value(), dtype=float) != 0):
            raise ValueError(f"the Drake {type(system).__name__} has a non-zero {offset}: it is "
                             "affine, not linear; shift it to its equilibrium first")
    period = float(system.time_period())
    return StateSpace(system.A(), system.B(), system.C(), system.D(), period or None)


def state_space_from(system) -> StateSpace:
    """A python-control, SciPy or Drake LTI system as a :class:`StateSpace` (same sample time).

    .. math::

        G(\\lambda) = C(\\lambda I - A)^{-1}B + D

    is kept: a state-space object's matrices are taken as they are, a transfer function is
    realized by its own library (python-control: a minimal realization; SciPy:
    ``to_ss()``). Also ``StateSpace.from_system``.

    Parameters
    ----------
    system
        One of :data:`SYSTEM_KINDS` (a hinfblocks ``StateSpace`` is returned unchanged).

    Raises
    ------
    TypeError
        For any other object (matrices go to ``StateSpace(A, B, C, D, dt)``).
    ValueError
        A discrete system without a sample time, or a Drake ``AffineSystem`` with
        non-zero offsets.

    Examples
    --------
    >>> from scipy import signal
    >>> g = state_space_from(signal.TransferFunction([1.0], [1.0, 2.0]))
    >>> g.n_states, g.dt, complex(g.evaluate(0.0)[0, 0])
    (1, None, (0.5+0j))
    """
    if isinstance(system, StateSpace):
        return system
    name = foreign_system_name(system)
    if name is not None and name.startswith("python-control"):
        return _from_control(system)
    if name is not None and name.startswith("SciPy"):
        return _from_scipy(system)
    if name is not None:
        return _from_drake(system)
    hint = (": matrices go to StateSpace(A, B, C, D, dt)"
            if isinstance(system, (list, tuple, np.ndarray)) else "")
    raise TypeError(f"expected {SYSTEM_KINDS}; got {type(system).__name__}{hint}")


def _block(value, name: str):
    return None if value is None else as_matrix(value, name)


def _size(blocks: dict, axis: int, what: str) -> int:
    """The one size the given blocks agree on along ``axis`` (0: rows), 0 if none is given."""
    sizes = {name: block.shape[axis] for name, block in blocks.items() if block is not None}
    if len(set(sizes.values())) > 1:
        raise ValueError(f"the blocks disagree on the size of {what}: "
                         + ", ".join(f"{name} gives {size}" for name, size in sizes.items()))
    return next(iter(sizes.values()), 0)


def plant_from_matrices(A, B1=None, B2=None, C1=None, C2=None, D11=None, D12=None, D21=None,
                        D22=None, *, dt: float | None = None, exogenous: str = "w",
                        control: str = "u", performance: str = "z", measured: str = "y",
                        state_names=None) -> GeneralizedPlant:
    """A generalized plant from the matrices of the standard form (Zhou & Doyle's names).

    .. math::

        \\dot x = A x + B_1 w + B_2 u, \\qquad
        z = C_1 x + D_{11} w + D_{12} u, \\qquad
        y = C_2 x + D_{21} w + D_{22} u

    (:math:`x_{k+1}` on the left for a sampled plant). Blocks not given are zero; the sizes
    of :math:`w, u, z, y` are read from the blocks that are given (a size no block gives is
    0). Also ``GeneralizedPlant.from_matrices``.

    Parameters
    ----------
    A : array_like, (n, n)
    B1, B2, C1, C2, D11, D12, D21, D22 : array_like, optional
    dt : float, optional
        Sample time in s of a discrete-time plant (``None``: continuous time).
    exogenous, control, performance, measured : str
        The names of :math:`w, u, z, y` (the synthesis functions take goals by these names).
    state_names : sequence of str, optional

    Raises
    ------
    TypeError
        A block that is not a matrix of real numbers.
    ValueError
        Blocks whose sizes disagree (the message names them), non-finite entries.

    Examples
    --------
    >>> plant = plant_from_matrices([[-1.0]], B1=[[1.0]], B2=[[1.0]], C1=[[1.0]], C2=[[1.0]],
    ...                             D12=[[0.1]])
    >>> plant.inputs, plant.outputs
    ((('w', 1), ('u', 1)), (('z', 1), ('y', 1)))
    """
    A = np.zeros((0, 0)) if np.size(A) == 0 else as_matrix(A, "A")
    blocks = {name: _block(value, name) for name, value in
              (("B1", B1), ("B2", B2), ("C1", C1), ("C2", C2), ("D11", D11), ("D12", D12),
               ("D21", D21), ("D22", D22))}
    nw = _size({k: blocks[k] for k in ("B1", "D11", "D21")}, 1, f"w ({exogenous!r})")
    nu = _size({k: blocks[k] for k in ("B2", "D12", "D22")}, 1, f"u ({control!r})")
    nz = _size({k: blocks[k] for k in ("C1", "D11", "D12")}, 0, f"z ({performance!r})")
    ny = _size({k: blocks[k] for k in ("C2", "D21", "D22")}, 0, f"y ({measured!r})")
    named_b = {exogenous: blocks["B1"], control: blocks["B2"]}
    named_c = {performance: blocks["C1"], measured: blocks["C2"]}
    named_d = {(performance, exogenous): blocks["D11"], (performance, control): blocks["D12"],
               (measured, exogenous): blocks["D21"], (measured, control): blocks["D22"]}
    return GeneralizedPlant.from_blocks(
        A, B={k: v for k, v in named_b.items() if v is not None},
        C={k: v for k, v in named_c.items() if v is not None},
        D={k: v for k, v in named_d.items() if v is not None},
        inputs=[(exogenous, nw), (control, nu)], outputs=[(performance, nz), (measured, ny)],
        state_names=state_names, dt=dt)


def _count(value, name: str, limit: int, what: str) -> int:
    if not is_integer(value):
        raise TypeError(f"{name} must be an int (the number of {what}); got "
                        f"{type(value).__name__}")
    if not 0 <= value <= limit:
        raise ValueError(f"{name} must be between 0 and {limit} (the system's {what}); "
                         f"got {value}")
    return int(value)


def plant_from_system(system, *, nmeas: int | None = None, ncon: int | None = None,
                      inputs=None, outputs=None, exogenous: str = "w", control: str = "u",
                      performance: str = "z", measured: str = "y",
                      state_names=None) -> GeneralizedPlant:
    """A generalized plant from one LTI system of another library, partitioned into signals.

    ::

        z <──┤     ├<── w          inputs  = [w, u]  (u: the last ncon)
             │  P  │
        y <──┤     ├<── u          outputs = [z, y]  (y: the last nmeas)

    Either ``nmeas`` and ``ncon`` (python-control's ``hinfsyn`` convention; the groups are
    then named ``exogenous``, ``control``, ``performance``, ``measured``), or ``inputs``
    and ``outputs`` as ``(name, size)`` groups in order (any number of groups). Also
    ``GeneralizedPlant.from_system``.

    Parameters
    ----------
    system
        One of :data:`SYSTEM_KINDS` (see :func:`state_space_from`).
    nmeas, ncon : int
        Number of measured outputs and of control inputs (the last ones).
    inputs, outputs : sequence of (str, int) or dict
        Named signal groups instead of the counts.

    Raises
    ------
    TypeError
        A system of an unknown kind, or neither (or both) of the two ways to partition it.
    ValueError
        Counts or group sizes that do not fit the system.

    Examples
    --------
    >>> from scipy import signal
    >>> g = signal.StateSpace([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.1], [0.0, 0.0]])
    >>> plant = plant_from_system(g, nmeas=1, ncon=1)
    >>> plant.inputs, plant.outputs
    ((('w', 1), ('u', 1)), (('z', 1), ('y', 1)))
    """
    realization = state_space_from(system)
    counts_given = nmeas is not None and ncon is not None
    groups_given = inputs is not None and outputs is not None
    if (nmeas is None) != (ncon is None) or (inputs is None) != (outputs is None) or (
            counts_given == groups_given):
        raise TypeError("partition the system either by nmeas and ncon (the last ncon inputs "
                        "are the control, the last nmeas outputs the measurement) or by inputs "
                        "and outputs (named (name, size) groups); got "
                        f"nmeas={nmeas!r}, ncon={ncon!r}, inputs={inputs!r}, outputs={outputs!r}")
    if counts_given:
        m, p = realization.n_inputs, realization.n_outputs
        ncon = _count(ncon, "ncon", m, "inputs")
        nmeas = _count(nmeas, "nmeas", p, "outputs")
        inputs = [(exogenous, m - ncon), (control, ncon)]
        outputs = [(performance, p - nmeas), (measured, nmeas)]
    return GeneralizedPlant(realization, inputs, outputs, state_names)


def to_control(system: StateSpace):
    """``system`` as a python-control ``StateSpace`` (``dt = 0`` in continuous time).

    Also ``StateSpace.to_control()``. Imports python-control.
    """
    import control

    system = _checked(system, "to_control")
    return control.ss(system.A, system.B, system.C, system.D,
                      0 if system.dt is None else system.dt)


def to_scipy(system: StateSpace):
    """``system`` as a SciPy ``StateSpace`` (continuous ``lti``, or ``dlti`` with its ``dt``).

    Also ``StateSpace.to_scipy()``.
    """
    from scipy import signal

    system = _checked(system, "to_scipy")
    if system.dt is None:
        return signal.StateSpace(system.A, system.B, system.C, system.D)
    return signal.StateSpace(system.A, system.B, system.C, system.D, dt=system.dt)


def _checked(system, what: str) -> StateSpace:
    if not isinstance(system, StateSpace):
        raise TypeError(f"{what} needs a hinfblocks StateSpace; got {type(system).__name__}"
                        + (": convert it with StateSpace.from_system first"
                           if foreign_system_name(system) else ""))
    return system


def _coefficients(value, what: str) -> np.ndarray:
    try:
        array = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError) as error:
        raise TypeError(f"{what} must be a sequence of numbers; got {value!r}") from error
    if array.ndim != 1 or array.size == 0:
        raise TypeError(f"{what} must be a non-empty 1-D sequence of numbers; got {value!r}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be finite; got {array.tolist()}")
    return array


def _nested_siso(value, what: str):
    """The one entry of python-control's ``[[array]]`` num/den lists of a SISO system."""
    if isinstance(value, (list, tuple)) and value and isinstance(value[0], (list, tuple)):
        if len(value) != 1 or len(value[0]) != 1:
            raise NotSisoError(f"{what}: expected a SISO transfer function; got {len(value)} x "
                               f"{len(value[0])}")
        return value[0][0]
    return value


def siso_coefficients(system) -> tuple[np.ndarray, np.ndarray]:
    """``(numerator, denominator)`` of a SISO transfer function, highest power first.

    Parameters
    ----------
    system : tuple or transfer-function object
        ``(num, den)`` coefficient sequences, a python-control ``TransferFunction`` or a
        SciPy ``TransferFunction``/``lti`` (continuous time).

    Raises
    ------
    TypeError
        For any other object (the message names what was expected).
    NotSisoError
        For a MIMO transfer function (a ``TypeError`` and a ``ValueError``).
    ValueError
        For a discrete-time transfer function, or non-finite coefficients.

    Examples
    --------
    >>> num, den = siso_coefficients(([1.0, 30.0], [1.0, 0.1]))
    >>> num.tolist(), den.tolist()
    ([1.0, 30.0], [1.0, 0.1])
    """
    if isinstance(system, (tuple, list)) and len(system) == 2:
        num, den = system
    elif hasattr(system, "num") and hasattr(system, "den"):
        dt = getattr(system, "dt", None)
        if dt not in (None, 0) and dt is not False:
            raise ValueError(f"expected a continuous-time transfer function; this one has "
                             f"dt = {dt}")
        num = _nested_siso(system.num, "numerator")
        den = _nested_siso(system.den, "denominator")
    else:
        raise TypeError("expected a SISO transfer function: a (numerator, denominator) pair, a "
                        "python-control TransferFunction or a SciPy TransferFunction/lti; got "
                        f"{type(system).__name__}")
    return _coefficients(num, "numerator"), _coefficients(den, "denominator")
