"""A seeded family of mass–spring–damper chains of any size, for scaling studies.

:math:`N` masses :math:`m_i` in a line, the first tied to a wall; springs :math:`k_i` and
dampers :math:`c_i` between neighbours,

.. math::

    m_i \\ddot q_i = -k_i (q_i - q_{i-1}) - c_i (\\dot q_i - \\dot q_{i-1})
                    + k_{i+1} (q_{i+1} - q_i) + c_{i+1} (\\dot q_{i+1} - \\dot q_i)
                    + \\delta_{i1} d + \\delta_{iN} u

(:math:`q_0 = 0`; SI units: kg, N/m, N·s/m, m, N). The control force :math:`u` acts on the
last mass, the disturbance force :math:`d` on the first: actuation and the measured positions
:math:`y = [q_1, q_{\\lceil N/2 \\rceil}] + n` are not collocated. The performance output is
:math:`z = [q_1, q_N, \\rho u]` with :math:`\\rho` = :data:`EFFORT_WEIGHT`, and
:math:`w = [d, n]`. State :math:`x = [q; \\dot q]`, :math:`n = 2N` states.
"""

from __future__ import annotations

import numpy as np

from ..systems.plant import GeneralizedPlant

__all__ = ["EFFORT_WEIGHT", "NOISE_WEIGHT", "mass_spring_chain"]

#: Weight of the control force in z (m per N): 1 N of force costs as much as 1 cm of motion.
EFFORT_WEIGHT = 0.01
#: Size of the position-sensor noise in w (m per unit of w).
NOISE_WEIGHT = 1e-3


def mass_spring_chain(masses: int, seed: int = 0) -> GeneralizedPlant:
    """The chain of ``masses`` bodies (``2 * masses`` states) with seeded random parameters.

    Masses in [0.5, 2] kg, springs in [50, 150] N/m, dampers in [0.1, 0.5] N·s/m.

    Examples
    --------
    >>> plant = mass_spring_chain(5)
    >>> plant.n_states, plant.size("y"), plant.system.is_stable()
    (10, 2, True)
    """
    N = int(masses)
    if N < 2:
        raise ValueError(f"a chain needs at least 2 masses; got {masses}")
    rng = np.random.default_rng(seed)
    m, k, c = rng.uniform(0.5, 2, N), rng.uniform(50, 150, N), rng.uniform(0.1, 0.5, N)
    stiffness, damping = _coupling(k, N), _coupling(c, N)
    inverse_mass = np.diag(1.0 / m)
    Z, eye = np.zeros((N, N)), np.eye(N)
    A = np.block([[Z, eye], [-inverse_mass @ stiffness, -inverse_mass @ damping]])
    force_first, force_last = np.zeros((2 * N, 1)), np.zeros((2 * N, 1))
    force_first[N, 0], force_last[2 * N - 1, 0] = 1.0 / m[0], 1.0 / m[-1]
    sensed = [0, (N + 1) // 2 - 1]
    C_y = np.zeros((2, 2 * N))
    C_y[[0, 1], sensed] = 1.0
    C_z = np.zeros((3, 2 * N))
    C_z[0, 0], C_z[1, N - 1] = 1.0, 1.0
    return GeneralizedPlant.from_blocks(
        A, B={"w": np.hstack([force_first, np.zeros((2 * N, 2))]), "u": force_last},
        C={"z": C_z, "y": C_y},
        D={("z", "u"): np.array([[0.0], [0.0], [EFFORT_WEIGHT]]),
           ("y", "w"): np.hstack([np.zeros((2, 1)), NOISE_WEIGHT * np.eye(2)])},
        inputs=[("w", 3), ("u", 1)], outputs=[("z", 3), ("y", 2)])


def _coupling(values: np.ndarray, N: int) -> np.ndarray:
    """The tridiagonal matrix of springs (or dampers) ``values[i]`` between body i-1 and i."""
    K = np.zeros((N, N))
    for i, v in enumerate(values):
        K[i, i] += v
        if i > 0:
            K[i - 1, i - 1] += v
            K[i, i - 1] -= v
            K[i - 1, i] -= v
    return K
