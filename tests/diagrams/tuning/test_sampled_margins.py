"""Margins of sampled loops: the phase crossovers at z = ±1, and margin goals refused where the
opened loop would miss the one-sample delay of a feedthrough into a sampled block."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LinearSystem

from hinfblocks.blocks import AnalysisPoint, TunableGain
from hinfblocks.diagrams.tuning import GainGoal, margin_goal, tune
from hinfblocks.diagrams.tuning.margins import loop_margins
from hinfblocks.synthesis.systems.lti import StateSpace

PERIOD = 0.5


def _first_order(pole: float, gain: float) -> StateSpace:
    """:math:`L_r(z) = -g/(z - p)`, i.e. the loop :math:`L = -L_r = g/(z - p)`."""
    return StateSpace([[pole]], [[1.0]], [[-gain]], [[0.0]], dt=PERIOD)


@pytest.mark.parametrize(("pole", "gain", "crossing"),
                         [(-0.5, 0.2, -1.0), (0.5, 0.2, -1.0), (0.5, -0.3, 1.0)])
def test_a_crossing_at_either_end_of_the_circle_is_a_gain_margin(pole, gain, crossing):
    # L = g/(z - p) is real at z = ±1; with 1 + k L = 0 the closed-loop pole is z = p - k g,
    # on the circle at z = crossing for k = (p - crossing)/g: 2.5 (L(-1) = -0.4, the case
    # python-control does not report), 7.5 (L(-1) = -0.133) and 5/3 (L(1) = -0.6)
    margins = loop_margins(_first_order(pole, gain))
    k = (pole - crossing) / gain
    assert margins["gain_margin_db"] == pytest.approx(20 * np.log10(k), rel=1e-9)
    assert margins["phase_crossover"] == pytest.approx(0.0 if crossing > 0 else np.pi / PERIOD)
    closed = pole - k * gain  # the closed-loop pole at that gain
    assert closed == pytest.approx(crossing)


def test_a_margin_goal_on_a_sampled_loop_with_a_plant_feedthrough_is_refused():
    # y = x + 0.5 u: the sampled gain reads u one sample late, and the loop opened at the
    # point on its output would not be (its margins would be the undelayed loop's)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", LinearSystem([[-1.0]], [[1.0]], [[1.0]], [[0.5]]))
    gain = builder.AddNamedSystem("k", TunableGain("y", "u", period=PERIOD))
    point = builder.AddNamedSystem("loop", AnalysisPoint(1))
    builder.Connect(plant.get_output_port(), gain.GetInputPort("y"))
    builder.Connect(gain.GetOutputPort("u"), point.signal_input)
    builder.Connect(point.signal_output, plant.get_input_port())
    builder.ExportOutput(plant.get_output_port(), "x")
    with pytest.raises(ValueError, match=r"the margin goals \['margins at loop .*'\] are not "
                                         r"available on a sampled loop whose plant passes a "
                                         r"tuned block's output straight to a tuned block's "
                                         r"input"):
        tune(builder.Build(), ["k"], [GainGoal("loop", "x"), margin_goal("loop")])
