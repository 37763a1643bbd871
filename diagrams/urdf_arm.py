"""Two-link arms from their URDFs, in absolute or joint coordinates, for the LPV/LFT chain.

Two URDFs ship as package data of :mod:`hinfblocks.blocks`, both serial chains whose
generalized coordinates are the *relative* joint angles :math:`q` and joint torques
:math:`\\tau_q = B u_a` (:math:`B` the plant's actuation matrix, :math:`u_a` the actuator
inputs): the paper's horizontal arm (:data:`ARM_URDF`, gravity does no work) and a vertical arm
with its motors at the joints and gravity in the plane of motion (:data:`VERTICAL_ARM_URDF`,
:func:`vertical_arm_plant`; torque limits :func:`actuator_effort_limits`). The plant's equations
(:func:`~hinfblocks.diagrams.symbolic.multibody_model`) are

.. math::

    M_q(q)\\,\\dot v + C(q, v)\\,v = \\tau_g(q) + \\tau_q .

**Gravity.** The chain linearizes along an equilibrium family with :math:`\\tau_e = 0`, which
gravity breaks. The design model is therefore the arm *without* gravity,
:math:`M_q \\dot v + C v = \\tau_q`: exactly the plant when :math:`\\tau_g \\equiv 0` (the
default ``gravity=None`` checks that), and the gravity-compensated arm for
``gravity="compensated"``, where the controller adds the holding torque
:math:`\\tau_c(q) = -\\tau_g(q)` (:func:`gravity_compensation_torque`) at the measured
configuration, the actuators get :math:`u_a = B^{-1}(\\tau_{fb} + \\tau_c(q))` and the loop
sees :math:`M_q \\dot v + C v = \\tau_{fb}`.

**Coordinates.** With :math:`q = S_c\\,\\xi` (:math:`\\xi` the design coordinates),
:math:`T = \\operatorname{diag}(S_c, S_c)` and design torques :math:`u` with
:math:`\\tau_q = S_c^{-\\top} u` (power balance),

.. math::

    \\dot x = T^{-1} f_q\\bigl(T x,\\; S_c^{-\\top} u\\bigr), \\qquad
    M(r) = S_c^\\top M_q(S_c \\xi)\\, S_c = M_0 + r M_1, \\qquad r = \\cos q_2,

* ``coordinates="absolute"`` (the paper's eq. (1)): :math:`\\xi = \\theta`,
  :math:`S_c = S` (:data:`~hinfblocks.blocks.arm_multibody.ABSOLUTE_TO_JOINT`),
  :math:`u = \\tau = S^\\top \\tau_q`, :math:`r = \\cos(\\theta_2 - \\theta_1)`;
* ``coordinates="joint"`` (a serial arm's own): :math:`\\xi = q`, :math:`S_c = I`,
  :math:`u = \\tau_q` (for motors at the joints with unit reduction, :math:`B = I` and
  :math:`u` *is* the actuator torques),
  :math:`M_q = \\begin{bmatrix} A + C + 2B\\cos q_2 & C + B\\cos q_2 \\\\
  C + B\\cos q_2 & C \\end{bmatrix}`, affine in :math:`r = \\cos q_2`.

:math:`M_0, M_1` are read off along the equilibrium family :math:`\\xi = (0, -\\arccos r)` of
:func:`~hinfblocks.synthesis.models.arm.plant.arm_lpv` (:math:`M_0 = M(0)`,
:math:`M_1 = M(1) - M(0)`; in both coordinates :math:`q = (0, -\\arccos r)` on it) and checked
to be affine in ``r``. The family is an equilibrium of the design model at :math:`u = 0`, and
its Jacobians depend on :math:`q` only through ``r``: at rest the force
:math:`\\tau_q - C(q, v)v` vanishes and :math:`C(q, v)v` is quadratic in :math:`v`, so
:math:`\\partial f / \\partial q = 0`, :math:`\\partial f / \\partial v = [I; 0]` and
:math:`\\partial f / \\partial u = [0; M(q)^{-1}]`, with :math:`M` a function of
:math:`\\cos q_2 = r` alone. With gravity left in, rest would need :math:`\\tau_e = -\\tau_g(q)`
and :math:`A` would carry :math:`M^{-1}\\partial\\tau_g/\\partial q`, which depends on
:math:`q_1` too.

The result is an :class:`~hinfblocks.synthesis.models.arm.plant.ArmEquations`: pass it as
``equations=`` to ``arm_lpv``, ``arm_lft``, ``arm_generalized_plant`` or ``design_arm`` and the
chain runs on the URDF instead of the hand-written eq. (1).
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import casadi as ca
import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from ..blocks.arm_multibody import ABSOLUTE_TO_JOINT
from ..synthesis.lpv import SymbolicModel
from ..synthesis.models.arm.model import R_RANGE
from ..synthesis.models.arm.plant import N_STATES, N_TORQUES, ArmEquations
from .symbolic import MultibodyModel, multibody_model

__all__ = [
    "AFFINE_MASS_RTOL",
    "ARM_URDF",
    "VERTICAL_ARM_URDF",
    "actuator_effort_limits",
    "arm_urdf_plant",
    "gravity_compensation_torque",
    "urdf_arm_equations",
    "vertical_arm_plant",
]

#: The paper's arm, package data of :mod:`hinfblocks.blocks` (path inside that package).
ARM_URDF = "models/two_link_horizontal.urdf"

#: The vertical arm with gravity and torque limits, package data of :mod:`hinfblocks.blocks`
#: (path inside that package; its numbers and their reasons are in the file's comment).
VERTICAL_ARM_URDF = "models/two_link_vertical.urdf"

#: Largest accepted departure of :math:`M(r)` from :math:`M_0 + r M_1` (and of :math:`M` from
#: its transpose), relative to :math:`\lVert M_0 \rVert`, on the check grid: Drake's mass
#: matrix and :math:`\cos(\arccos r)` are exact to a few ulps (~1e-16); a mass matrix that is
#: not affine in ``r`` misses by O(1).
AFFINE_MASS_RTOL = 1e-12

#: Points of the uniform r-grid on [-1, 1] on which the affinity of M(r) is checked.
_AFFINE_CHECK_POINTS = 11

#: :math:`S_c` of each choice of design coordinates, :math:`q = S_c \xi`.
_JOINT_FROM = {"absolute": ABSOLUTE_TO_JOINT, "joint": np.eye(N_TORQUES)}

#: How the design model may treat gravity: ``None`` (it must do no work on the plant) or this.
_GRAVITY_COMPENSATED = "compensated"


def arm_urdf_plant(urdf: str | Path | None = None) -> MultibodyPlant:
    """A finalized continuous MultibodyPlant parsed from ``urdf`` (default :data:`ARM_URDF`).

    Examples
    --------
    >>> plant = arm_urdf_plant()
    >>> plant.num_positions(), plant.num_actuated_dofs(), plant.time_step()
    (2, 2, 0.0)
    """
    if urdf is None:
        return _package_plant(ARM_URDF)
    if not isinstance(urdf, (str, Path)):
        raise TypeError(f"urdf must be a path (str or pathlib.Path); got {type(urdf).__name__}")
    if not Path(urdf).is_file():
        raise ValueError(f"no URDF file at {str(urdf)!r}")
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(urdf))
    plant.Finalize()
    return plant


def _package_plant(name: str) -> MultibodyPlant:
    path = importlib.resources.files("hinfblocks.blocks").joinpath(name)
    with importlib.resources.as_file(path) as file:
        return arm_urdf_plant(file)


def vertical_arm_plant() -> MultibodyPlant:
    """The vertical two-link arm of :data:`VERTICAL_ARM_URDF` as a finalized continuous plant.

    Joints ``shoulder`` and ``elbow`` about the horizontal axis :math:`-y`, relative angles
    :math:`q` (rad) with :math:`q = 0` stretched horizontally along :math:`+x` and positive
    angles lifting the arm; gravity :math:`g = 9.81` m/s² along :math:`-z`; actuators
    ``shoulder_motor`` and ``elbow_motor`` (N·m, actuation matrix :math:`I`). Upper arm
    0.5 m, 4 kg; forearm 0.4 m, 2.5 kg, with a 0.5 kg payload at its tip, so that
    :math:`A = 1.0833`, :math:`B = 0.35`, :math:`C = 0.21383` kg·m² in
    :math:`M_q = \\begin{bmatrix} A + C + 2B\\cos q_2 & C + B\\cos q_2 \\\\
    C + B\\cos q_2 & C \\end{bmatrix}`.

    Examples
    --------
    >>> plant = vertical_arm_plant()
    >>> context = plant.CreateDefaultContext()        # q = 0: stretched horizontally
    >>> [round(float(t), 3) for t in -plant.CalcGravityGeneralizedForces(context)]
    [31.392, 6.867]
    >>> actuator_effort_limits(plant).tolist()
    [50.0, 12.0]
    """
    return _package_plant(VERTICAL_ARM_URDF)


def actuator_effort_limits(plant: MultibodyPlant) -> np.ndarray:
    """Each actuator's effort limit (N·m for a revolute joint), in the order of the plant's
    actuation input :math:`u_a` (``JointActuator.effort_limit()``, the URDF's
    ``<limit effort=...>``). The plant clamps its actuation input to them itself, the
    continuous plant included (pinned by the tests), so a loop that commands more gets
    :math:`\\pm` the limit.

    Raises
    ------
    TypeError
        For anything but a float MultibodyPlant.
    ValueError
        For a plant that is not finalized, or an actuator without a finite limit.
    """
    if not isinstance(plant, MultibodyPlant):
        raise TypeError(f"plant must be a float MultibodyPlant; got {type(plant).__name__}")
    if not plant.is_finalized():
        raise ValueError("expected a finalized MultibodyPlant; call Finalize() first")
    limits = np.empty(plant.num_actuated_dofs())
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        limit = actuator.effort_limit()
        if not np.isfinite(limit):
            raise ValueError(f"actuator {actuator.name()!r} has no finite effort limit (got "
                             f"{limit}); give its joint a <limit effort=...> in the URDF")
        limits[actuator.input_start():actuator.input_start() + actuator.num_inputs()] = limit
    return limits


def _check_two_link(plant: MultibodyPlant, B: np.ndarray):
    sizes = (plant.num_positions(), plant.num_velocities(), plant.num_actuated_dofs())
    if sizes != (N_TORQUES, N_TORQUES, N_TORQUES):
        raise ValueError(f"expected a two-joint, fully actuated arm (2 positions, 2 velocities, "
                         f"2 actuators); got {sizes}")
    if np.linalg.matrix_rank(B) < N_TORQUES:
        raise ValueError(f"the actuation matrix of the arm must be invertible; got {B.tolist()}")


def _arm_terms(plant: MultibodyPlant) -> MultibodyModel:
    """The plant's CasADi terms, checked to be a fully actuated two-joint arm."""
    terms = multibody_model(plant)
    _check_two_link(plant, np.asarray(terms.actuation_matrix, dtype=float))
    return terms


def _joint_from(coordinates) -> np.ndarray:
    if not isinstance(coordinates, str):
        raise TypeError(f"coordinates must be a str, one of {list(_JOINT_FROM)}; got "
                        f"{coordinates!r}")
    if coordinates not in _JOINT_FROM:
        raise ValueError(f"coordinates must be one of {list(_JOINT_FROM)}; got {coordinates!r}")
    return _JOINT_FROM[coordinates]


def _design_model(terms: MultibodyModel, joint_from: np.ndarray) -> SymbolicModel:
    """:math:`\\dot x = T^{-1} f_q(T x, S_c^{-\\top} u)` of :math:`M_q \\dot v + C v =
    \\tau_q`, parameter r."""
    torque = ca.SX.sym("tau_q", N_TORQUES)
    joint_dynamics = ca.Function(
        "joint_dynamics", [terms.model.states, torque],
        [ca.vertcat(terms.model.xdot[:N_TORQUES],
                    ca.solve(terms.mass_matrix, torque - terms.bias))])
    T = ca.DM(np.kron(np.eye(2), joint_from))
    T_inverse = ca.DM(np.kron(np.eye(2), np.linalg.inv(joint_from)))
    torque_map = ca.DM(np.linalg.inv(joint_from).T)

    def dynamics(x, u, p):
        return ca.mtimes(T_inverse, joint_dynamics(ca.mtimes(T, x), ca.mtimes(torque_map, u)))

    return SymbolicModel.from_function(dynamics, N_STATES, N_TORQUES, {"r": R_RANGE})


def _mass_coefficients(terms: MultibodyModel, joint_from: np.ndarray,
                       coordinates: str) -> tuple[np.ndarray, np.ndarray]:
    """``(M0, M1)`` of :math:`S_c^\\top M_q(S_c\\xi) S_c` along :math:`\\xi = (0, -\\arccos r)`."""
    mass_matrix = terms.function()
    S = joint_from

    def design(r: float) -> np.ndarray:
        q = S @ np.array([0.0, -np.arccos(r)])
        return S.T @ np.array(mass_matrix(q, np.zeros(N_TORQUES))[0], dtype=float) @ S

    M0 = design(0.0)
    M1 = design(1.0) - M0
    scale = np.linalg.norm(M0)
    for r in np.linspace(*R_RANGE, _AFFINE_CHECK_POINTS):
        M = design(r)
        departure = max(np.abs(M - (M0 + r * M1)).max(), np.abs(M - M.T).max()) / scale
        if not departure <= AFFINE_MASS_RTOL:
            raise ValueError(f"the mass matrix in {coordinates} coordinates is not a symmetric "
                             f"affine M0 + r M1 in r = cos q2: off by {departure:.3g} "
                             f"(relative) at r = {r:g} > {AFFINE_MASS_RTOL:g}")
    return 0.5 * (M0 + M0.T), 0.5 * (M1 + M1.T)


def _check_gravity(gravity, terms: MultibodyModel, plant: MultibodyPlant):
    choices = f"None (gravity must do no work on the arm) or {_GRAVITY_COMPENSATED!r}"
    if gravity is not None and gravity != _GRAVITY_COMPENSATED:
        raise ValueError(f"gravity must be {choices}; got {gravity!r}")
    if gravity is None and not terms.gravity.is_zero():
        raise ValueError(
            f"gravity does work on {_plant_name(plant)} (tau_g(q) is not identically zero), "
            f"and the LPV/LFT chain linearizes at rest with zero torque; say "
            f"how the design handles it: gravity={_GRAVITY_COMPENSATED!r} (the controller adds "
            f"gravity_compensation_torque(plant) as a feed-forward; the design model is "
            f"M v' + C v = tau_fb). The choices: {choices}")


def urdf_arm_equations(plant: MultibodyPlant | None = None, *, coordinates: str = "absolute",
                       gravity: str | None = None) -> ArmEquations:
    """The arm's :class:`~hinfblocks.synthesis.models.arm.plant.ArmEquations` from a
    MultibodyPlant (default :func:`arm_urdf_plant`), in absolute or joint coordinates.

    .. math::

        \\dot x = T^{-1} f_q\\bigl(T x,\\; S_c^{-\\top} u\\bigr), \\qquad
        M(r) = S_c^\\top M_q S_c = M_0 + r M_1, \\qquad r = \\cos q_2,

    with :math:`f_q` the design model :math:`M_q(q)\\dot v + C(q, v)v = \\tau_q` (the plant
    without gravity), :math:`x = [\\xi_1, \\xi_2, \\dot\\xi_1, \\dot\\xi_2]` (rad, rad/s),
    :math:`u` (N·m), the scheduling parameter :math:`r \\in [-1, 1]` and :math:`M_0, M_1`
    (kg·m²) from the plant's own mass matrix; nothing of the hand-written eq. (1) is used. The
    plant's actuators take :math:`u_a = B^{-1}(S_c^{-\\top} u + \\tau_c(q))`, with
    :math:`\\tau_c = 0` unless gravity is compensated (see the module's docstring).

    Parameters
    ----------
    plant : pydrake.multibody.plant.MultibodyPlant, optional
        Finalized, continuous, two revolute joints with relative angles :math:`q`, two
        actuators with an invertible actuation matrix :math:`B`.
    coordinates : {"absolute", "joint"}
        ``"absolute"``: the paper's :math:`\\xi = \\theta`, :math:`q = S\\theta`
        (:data:`~hinfblocks.blocks.arm_multibody.ABSOLUTE_TO_JOINT`), :math:`u = S^\\top
        \\tau_q`. ``"joint"``: :math:`\\xi = q`, :math:`u = \\tau_q` (a serial arm's motors
        at the joints).
    gravity : {None, "compensated"}
        ``None``: the plant's gravity must do no work (:math:`\\tau_g \\equiv 0`, e.g. the
        horizontal arm). ``"compensated"``: the controller adds
        :func:`gravity_compensation_torque` as a feed-forward; the design model is the arm
        without gravity.

    Raises
    ------
    TypeError
        For anything but a float MultibodyPlant.
    ValueError
        For an unknown ``coordinates`` or ``gravity``; a plant without two positions,
        velocities and actuators, with a singular actuation matrix, on which gravity does work
        while ``gravity=None``, or whose mass matrix in the chosen coordinates is not affine in
        ``r``.

    Examples
    --------
    >>> from hinfblocks.synthesis.models.arm.plant import arm_lft
    >>> equations = urdf_arm_equations()
    >>> [round(float(m), 4) for m in (equations.M0[0, 0], equations.M1[0, 1], equations.M0[1, 1])]
    [5.6794, 1.473, 1.7985]
    >>> arm_lft(True, equations=equations).delta_size
    2
    >>> vertical = urdf_arm_equations(vertical_arm_plant(), coordinates="joint",
    ...                               gravity="compensated")
    >>> np.round(vertical.M1, 4).tolist()                      # [[2B, B], [B, 0]]
    [[0.7, 0.35], [0.35, 0.0]]
    """
    plant = arm_urdf_plant() if plant is None else plant
    joint_from = _joint_from(coordinates)
    terms = _arm_terms(plant)
    _check_gravity(gravity, terms, plant)
    M0, M1 = _mass_coefficients(terms, joint_from, coordinates)
    source = f"{_plant_name(plant)} in {coordinates} coordinates"
    if gravity is not None:
        source += ", gravity compensated"
    return ArmEquations(_design_model(terms, joint_from), M0, M1, source)


def gravity_compensation_torque(plant: MultibodyPlant, *,
                                coordinates: str = "absolute") -> ca.Function:
    """The torque that holds the arm still against gravity, :math:`\\tau_c = -\\tau_g`, as a
    CasADi function of the configuration in the design coordinates.

    .. math::

        \\tau_c(\\xi) = -S_c^\\top \\tau_g(S_c \\xi),

    with :math:`\\tau_g` Drake's ``CalcGravityGeneralizedForces`` (on the right-hand side of
    :math:`M \\dot v + C v = \\tau_g + \\tau_q`) and :math:`S_c` as in
    :func:`urdf_arm_equations` (:math:`S_c = I` for ``"joint"``). Added to the feedback torque
    :math:`u` of the ``gravity="compensated"`` design, the actuators get
    :math:`u_a = B^{-1} S_c^{-\\top}(u + \\tau_c(\\xi))`. For the vertical arm in joint
    coordinates it is :math:`g\\,[(m_1 l_{c1} + m_2 l_1)\\cos q_1 + m_2 l_{c2}\\cos(q_1 + q_2);\\;
    m_2 l_{c2} \\cos(q_1 + q_2)]`.

    Returns
    -------
    casadi.Function
        ``gravity_compensation(xi) -> tau`` (rad → N·m), two entries each.

    Raises
    ------
    TypeError, ValueError
        As :func:`urdf_arm_equations` for the plant and ``coordinates``.

    Examples
    --------
    >>> tau_c = gravity_compensation_torque(vertical_arm_plant(), coordinates="joint")
    >>> np.array(tau_c([0.0, 0.0])).ravel().round(3).tolist()  # stretched horizontally
    [31.392, 6.867]
    >>> np.array(tau_c([np.pi / 3, -np.pi / 3])).ravel().round(2).tolist()  # forearm level
    [19.13, 6.87]
    """
    joint_from = _joint_from(coordinates)
    terms = _arm_terms(plant)
    gravity = ca.Function("gravity", [terms.positions], [terms.gravity])
    angles = ca.SX.sym("xi", N_TORQUES)
    holding = -ca.mtimes(ca.DM(joint_from.T), gravity(ca.mtimes(ca.DM(joint_from), angles)))
    return ca.Function("gravity_compensation", [angles], [holding], ["xi"], ["tau"])


def _plant_name(plant: MultibodyPlant) -> str:
    """The plant's models by name (those after the world and default instances)."""
    names = [plant.GetModelInstanceName(ModelInstanceIndex(i))
             for i in range(2, plant.num_model_instances())]
    return f"the MultibodyPlant of {', '.join(names) or repr(plant.get_name())}"
