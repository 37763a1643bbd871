"""Active damping of a lightly damped oscillator: an SOF problem given as python-control objects.

    x'' + 2 zeta w0 x' + w0^2 x = w + u,   z = [x; u],   y = [x; x'],   u = K y

The plant comes in as a python-control ``StateSpace`` (python-control's ``nmeas``/``ncon``
partition), the gain is designed by the generic front ``sof_synthesis`` (minimizing the
closed-loop H-infinity norm from w to z), comes back as a python-control system, has its
closed-loop norm recomputed by python-control, and runs as a Drake block against the plant
as a Drake ``LinearSystem``, checked against the closed loop's matrix exponential.

    python examples/sof_python_control.py
"""

import control
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from scipy.linalg import expm

import hinfblocks.synthesis as hs
from hinfblocks.blocks import LtiController, to_drake
from hinfblocks.synthesis.sof import sof_synthesis

W0, ZETA = 2.0, 0.01  # natural frequency (rad/s) and damping ratio of the oscillator
A = np.array([[0.0, 1.0], [-W0**2, -2 * ZETA * W0]])
B = np.array([[0.0, 0.0], [1.0, 1.0]])  # columns: w (disturbance force), u (control force)
C = np.array([[1.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])  # rows: z = [x, u], y = [x, v]
D = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
P = control.ss(A, B, C, D)

plant = hs.GeneralizedPlant.from_system(P, nmeas=2, ncon=1)
design = sof_synthesis(plant, objective=("z", "w"))
K = design.to_control()  # a static python-control system, u = K y
closed = P.lft(K, nu=1, ny=2)  # python-control's own lower LFT
open_loop_norm = control.linfnorm(P[0, 0])[0]
closed_loop_norm = control.linfnorm(closed)[0]

builder = DiagramBuilder()
oscillator = builder.AddSystem(to_drake(control.ss(A, B[:, 1:], C[2:], 0)))  # u -> y
controller = builder.AddSystem(LtiController(design, inputs="measurement", outputs="force"))
builder.Connect(oscillator.get_output_port(), controller.measurement_input)  # [x, v]
builder.Connect(controller.force_output, oscillator.get_input_port())
simulator = Simulator(builder.Build())
simulator.get_mutable_integrator().set_target_accuracy(1e-10)
simulator.get_mutable_context().SetContinuousState([1.0, 0.0])  # released from x = 1 m
simulator.AdvanceTo(5.0)
x_drake = simulator.get_context().get_continuous_state_vector().CopyToVector()
x_exact = expm((A + B[:, 1:] @ design.gain @ C[2:]) * 5.0) @ [1.0, 0.0]

print(f"gain K = {np.round(design.gain, 4).tolist()}")
print(f"open-loop |T_zw|_inf = {open_loop_norm:.6g}, closed loop: {design.verified_value:.6g} "
      f"(hinfblocks), {closed_loop_norm:.6g} (python-control)")
print(f"Drake x(5 s) = {np.round(x_drake, 8).tolist()}, exact {np.round(x_exact, 8).tolist()}")
