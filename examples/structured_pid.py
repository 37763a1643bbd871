"""Decentralized PID with a derivative filter on a 2 x 2 plant of two coupled oscillators.

    x1'' = -4 x1 - 0.2 x1' + x2 + u1 + 0.2 u2 + w1,     y1 = x1 + 0.01 n1
    x2'' = x1 - 9 x2 - 0.3 x2' + 0.1 u1 + u2 + w2,      y2 = x2 + 0.01 n2
    z = [x1, x2, 0.1 u1, 0.1 u2],   u_i = PID_i(y_i)   (no cross terms)

``structured_synthesis`` tunes one PID per channel (kp, ki, kd and the filter time constant
of each, u_i = (kp + ki/s + kd s/(tau s + 1)) y_i) for the smallest closed-loop H-infinity
norm from [w; n] to z with a decay margin of 0.05 1/s, from four seeded starts, and verifies
the result (stability, level-set peak, GKYP certificate). python-control then closes the
loop itself (its own LFT of the plant with the controller as a python-control system) and
recomputes the norm.

    python examples/structured_pid.py
"""

import control
import numpy as np

import hinfblocks.synthesis as hs
from hinfblocks.synthesis.lmi.gkyp import FrequencyRange
from hinfblocks.synthesis.sof.problem import DecayMargin, GainBound, SofProblem
from hinfblocks.synthesis.structured import Pid, static_gain, structured_synthesis

A = np.array([[0, 1, 0, 0], [-4, -0.2, 1, 0], [0, 0, 0, 1], [1, 0, -9, -0.3]], float)
B = np.array([[0, 0], [1, 0.2], [0, 0], [0.1, 1]], float)  # forces on the two masses (N)
C = np.array([[1, 0, 0, 0], [0, 0, 1, 0]], float)  # the two positions (m)
plant = hs.GeneralizedPlant.from_blocks(
    A, B={"w": np.hstack([B, np.zeros((4, 2))]), "u": B},
    C={"z": np.vstack([C, np.zeros((2, 4))]), "y": C},
    D={("z", "u"): np.vstack([np.zeros((2, 2)), 0.1 * np.eye(2)]),
       ("y", "w"): np.hstack([np.zeros((2, 2)), 0.01 * np.eye(2)])},
    inputs=[("w", 4), ("u", 2)], outputs=[("z", 4), ("y", 2)])
problem = SofProblem(plant, GainBound("z", "w", FrequencyRange.full()), decay=DecayMargin(0.05))

pid = structured_synthesis(problem, Pid(2), starts=4, seed=0)
diagonal = structured_synthesis(problem, static_gain(2, 2, free=np.eye(2, dtype=bool)),
                                starts=4, seed=0)

P = control.ss(*(getattr(plant.system, m) for m in "ABCD"))
closed = P.lft(pid.to_control(), nu=2, ny=2)  # python-control's own interconnection
closed_loop_norm = float(control.linfnorm(closed)[0])
kp, ki, kd, log_tau = np.split(pid.theta, 4)

print(f"PID per channel: kp = {np.round(kp, 4).tolist()}, ki = {np.round(ki, 4).tolist()}, "
      f"kd = {np.round(kd, 4).tolist()}, tau = {np.round(np.exp(log_tau), 5).tolist()} s")
print(f"closed-loop |T|_inf = {pid.verified_value:.6g} (hinfblocks, certified "
      f"{pid.certified}), {closed_loop_norm:.6g} (python-control); a diagonal static gain "
      f"reaches {diagonal.verified_value:.6g}")
