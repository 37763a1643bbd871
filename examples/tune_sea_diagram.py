"""Tune the SEA's stiffness controller inside a Drake diagram built from the blocks.

The Fig. 2 loop of Yu & Zou (2019), wired by hand, with a ``TunableGain`` where the designed
``StaticOutputFeedback`` would go; the goals are the paper's: the weighted torque error over
the 0–5 Hz band from the handle angle (minimized) and a decay margin of 0.5 1/s. ``tune``
linearizes the diagram with the gain cut out, runs the structured engine, writes the gain
into the context and checks both goals on the tuned diagram linearized again.

    python examples/tune_sea_diagram.py
"""

from pydrake.systems.framework import DiagramBuilder

from hinfblocks.blocks import DesiredStiffness, IdentifiedSEA, TunableGain
from hinfblocks.diagrams.tuning import DecayGoal, GainGoal, tune
from hinfblocks.synthesis.models.sea.model import (
    WEIGHT_DENOMINATOR,
    WEIGHT_NUMERATOR,
    SeaParameters,
)

params = SeaParameters()
builder = DiagramBuilder()
sea = builder.AddNamedSystem("sea", IdentifiedSEA(params))
stiffness = builder.AddNamedSystem("desired_stiffness",
                                   DesiredStiffness(0.6 * params.spring_stiffness))
controller = builder.AddNamedSystem(
    "controller", TunableGain(["interaction_torque", "torque_error"], "commanded_speed"))
builder.Connect(controller.commanded_speed_output, sea.commanded_speed_input)
builder.Connect(sea.interaction_torque_output, stiffness.interaction_torque_input)
builder.Connect(sea.interaction_torque_output, controller.interaction_torque_input)
builder.Connect(stiffness.torque_error_output, controller.torque_error_input)
builder.ExportInput(sea.handle_angle_input, "handle_angle")
builder.ConnectInput("handle_angle", stiffness.handle_angle_input)
builder.ExportOutput(stiffness.torque_error_output, "torque_error")
diagram = builder.Build()

context = diagram.CreateDefaultContext()
result = tune(diagram, ["controller"], [
    GainGoal("handle_angle", "torque_error", band_hz=(0.0, 5.0),
             weight=(WEIGHT_NUMERATOR, WEIGHT_DENOMINATOR)),
    DecayGoal(0.5)], operating_points=[context])

if __name__ == "__main__":
    print(result.report())
    print(f"K = {result.gains['controller'].ravel()} (rad/s)/(N·m)")
