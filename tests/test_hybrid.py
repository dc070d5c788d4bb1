"""The hybrid integrator's own evaluation of DOP853's interpolant, pinned to scipy's."""

import numpy as np
from scipy.integrate import DOP853

from drumc.physics.hybrid import _position_of


def _forced_pendulum(t, y):
    """A nonlinear oscillator with a time-varying drive: every step's interpolant differs."""
    return np.array([y[1], -40.0 * np.sin(y[0]) * (1.0 + 0.5 * np.sin(7.0 * t)) - 0.3 * y[1]])


def test_position_of_matches_scipys_dense_output_on_every_step():
    solver = DOP853(_forced_pendulum, 0.0, np.array([1.2, 0.0]), 3.0, rtol=1e-10, atol=1e-12)
    steps = 0
    while solver.status == "running":
        solver.step()
        dense = solver.dense_output()
        position = _position_of(dense)
        for s in np.linspace(solver.t_old, solver.t, 9):
            assert abs(position(float(s)) - float(dense(s)[0])) <= 1e-12
        steps += 1
    assert solver.status == "finished" and steps > 50
