"""A pendulum θ̈ = −(g/l) sin θ + τ/(m l²) + w₁ scheduled on g/l ∈ [10, 30] 1/s² (raw units).

CasADi linearizes it about θ = 0 (A = [[0, 1], [−g/l, 0]]); the LFT and the generalized plant keep
the declared range; ``lft_synthesis`` normalizes it and checks the frozen loops over [10, 30]; Drake
simulates the pendulum with the scheduled controller fed the measured g/l. z = [θ, 0.1 τ],
y = θ + 0.05 w₂. Run: ``python examples/scheduled_pendulum.py``.
"""

import casadi as ca
import numpy as np
from pydrake.examples import PendulumPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain

import hinfblocks.synthesis as hs
from hinfblocks.blocks import LftScheduledController

MASS, LENGTH, THETA0, DURATION = 1.0, 0.5, 0.2, 3.0  # kg, m, rad, s

model = hs.lpv.SymbolicModel.from_function(  # inputs v = [w₁ (rad/s²), w₂, τ (N·m)]
    lambda x, v, p: ca.vertcat(x[1], -p["g_over_l"] * ca.sin(x[0]) + v[2] / (MASS * LENGTH**2)
                               + v[0]),
    2, 3, {"g_over_l": (10.0, 30.0)}, lambda x, v, p: ca.vertcat(x[0], 0.1 * v[2],
                                                                 x[0] + 0.05 * v[1]))
lpv = hs.lpv.linearize_family(model, lambda p: ca.vertcat(0, 0), lambda p: ca.vertcat(0, 0, 0))
plant = hs.lpv.lpv_to_lft(lpv).generalized_plant(2, inputs=[("w", 2), ("u", 1)],
                                                 outputs=[("z", 2), ("y", 1)])
design = hs.lft_synthesis(plant, backoff=1.1)
print(f"gamma {design.design_level:.4f}; frozen check: {design.frozen.describe()}")


def simulate(g_over_l: float) -> float:
    """|θ| (rad) at the end of the run from θ₀, the controller fed the measured g/l."""
    builder = DiagramBuilder()
    pendulum = builder.AddSystem(PendulumPlant())
    controller = builder.AddSystem(LftScheduledController(design.controller))
    angle = builder.AddSystem(MatrixGain(np.array([[1.0, 0.0]])))
    measured = builder.AddSystem(ConstantVectorSource([g_over_l]))
    builder.Connect(pendulum.get_state_output_port(), angle.get_input_port())
    builder.Connect(angle.get_output_port(), controller.y_input)
    builder.Connect(measured.get_output_port(), controller.scheduling_parameter_input)
    builder.Connect(controller.u_output, pendulum.get_input_port())
    simulator = Simulator(builder.Build())
    context = pendulum.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    context.get_mutable_numeric_parameter(0).SetFromVector(  # mass, length, damping, gravity
        [MASS, LENGTH, 0.0, g_over_l * LENGTH])
    context.SetContinuousState([THETA0, 0.0])
    simulator.AdvanceTo(DURATION)
    return abs(context.get_continuous_state_vector()[0])


final_errors = {p: simulate(p) for p in (10.0, 20.0, 30.0)}
for p, error in final_errors.items():
    print(f"g/l = {p:4.1f} 1/s^2: |theta({DURATION:g} s)| = {error:.2e} rad from {THETA0} rad")
