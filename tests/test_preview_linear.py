"""The per-tick loop against linear theory: scipy's discrete-time simulation and the
analytic second-order response (the loop with its nonlinear parts switched off)."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import signal

from drumc.compiler import compile_file_full
from drumc.physics.stick import MINIBALL
from drumc.preview import LoopState, arm_for, default_plant, simulate
from drumc.preview.linear import closed_loop, is_stable

LINEAR = dict(saturation=False, contact=False, quantization=False, coulomb_friction=False,
              gravity=False)  # fmt: skip


def linear_plant(**changes):
    return replace(default_plant(), **LINEAR, **changes)


def independent_loop(plant, arm):
    """The closed loop built from its parts with scipy, not from drumc.preview.linear:
    the stick's ZOH discretisation, the PID's transfer function, a delay line."""
    dt = 1.0 / plant.rate
    J, b = arm.inertia, plant.viscous
    Ap, Bp, Cp, _, _ = signal.cont2discrete(
        (np.array([[0.0, 1.0], [0.0, -b / J]]), np.array([[0.0], [1.0 / J]]),
         np.array([[1.0, 0.0]]), np.zeros((1, 1))), dt, method="zoh")  # fmt: skip
    tf, kp, ki, kd = plant.derivative_filter, plant.kp, plant.ki, plant.kd
    # kp + ki·dt·z/(z−1) + kd·(z−1)/((tf+dt)·z − tf): the discrete PID of Eq. 1
    parts = [signal.tf2ss([kd, -kd], [tf + dt, -tf])]
    if ki:
        parts.append(signal.tf2ss([ki * dt, 0.0], [1.0, -1.0]))
    Ac = np.zeros((0, 0))
    Bc, Cc, Dc = np.zeros((0, 1)), np.zeros((1, 0)), kp
    for A, B, C, D in parts:
        Ac = np.block([[Ac, np.zeros((len(Ac), len(A)))], [np.zeros((len(A), len(Ac))), A]])
        Bc, Cc, Dc = np.vstack([Bc, B]), np.hstack([Cc, C]), Dc + D[0, 0]
    d = plant.delay_ticks
    Ad, Bd = np.eye(d, k=-1), np.eye(d, 1)
    Cd = np.eye(1, d, d - 1)
    if d == 0:  # no delay line: v = u
        n_p, n_c = 2, len(Ac)
        A = np.block([[Ap - Dc * Bp @ Cp, Bp @ Cc], [-Bc @ Cp, Ac]])
        B = np.vstack([Dc * Bp, Bc])
        return A, B, np.hstack([Cp, np.zeros((1, n_c))]), np.zeros((1, 1)), dt
    # e = r − Cp·xp; u = Cc·xc + Dc·e; v = Cd·xd (the command d ticks ago)
    n_p, n_c = 2, len(Ac)
    A = np.zeros((n_p + n_c + d, n_p + n_c + d))
    B = np.zeros((n_p + n_c + d, 1))
    P, Cs, Ds = slice(0, n_p), slice(n_p, n_p + n_c), slice(n_p + n_c, None)
    A[P, P] = Ap
    A[P, Ds] = Bp @ Cd
    A[Cs, P] = -Bc @ Cp
    A[Cs, Cs] = Ac
    B[Cs] = Bc
    A[Ds, P] = -Bd * Dc @ Cp
    A[Ds, Cs] = Bd @ Cc
    A[Ds, Ds] = Ad
    B[Ds] = Bd * Dc
    C = np.hstack([Cp, np.zeros((1, n_c + d))])
    return A, B, C, np.zeros((1, 1)), dt


def library_response(plant, arm, reference):
    system = independent_loop(plant, arm)
    x0 = np.zeros(len(system[0]))
    x0[0] = reference[0]
    _, y, _ = signal.dlsim(system, reference, x0=x0)
    return y[:, 0]


@pytest.fixture(scope="module")
def alive():
    return compile_file_full("scores/alive.drum").stream


@pytest.mark.parametrize("delay", [0.0, 0.001, 0.003])
def test_step_matches_the_library_to_1e_9(delay):
    plant = linear_plant(delay=delay)
    arm = arm_for(plant, MINIBALL, -math.inf, 1.0)
    step = np.full(4000, 0.3)
    step[:10] = 0.0
    tracked = simulate(step, plant, arm).angle
    assert np.max(np.abs(tracked - library_response(plant, arm, step))) < 1e-9
    assert abs(tracked[-1] - 0.3) < 1e-3  # and it settles: the integral removes the error


def test_alive_matches_the_library_to_1e_9(alive):
    plant = linear_plant()
    arm = arm_for(plant, MINIBALL, alive.head, 0.86)
    tracked = simulate(alive.angles, plant, arm).angle
    error = np.max(np.abs(tracked - library_response(plant, arm, alive.angles)))
    assert error < 1e-9


def test_no_viscous_friction_is_a_pure_inertia():
    plant = linear_plant(viscous=0.0, ki=0.0)
    arm = arm_for(plant, MINIBALL, -math.inf, 1.0)
    ramp = np.linspace(0.0, 0.4, 2000)
    tracked = simulate(ramp, plant, arm).angle
    assert np.max(np.abs(tracked - library_response(plant, arm, ramp))) < 1e-9


def test_the_stability_model_has_the_library_loops_poles():
    plant = linear_plant(delay=0.002)
    arm = arm_for(plant, MINIBALL, -math.inf, 1.0)
    ours = np.sort_complex(np.linalg.eigvals(closed_loop(plant, arm, plant.kp, plant.ki,
                                                          plant.kd)[0]))  # fmt: skip
    theirs = np.sort_complex(np.linalg.eigvals(independent_loop(plant, arm)[0]))
    # The loop keeps the last error beside the filtered derivative: one state more
    # than a minimal realisation, whose pole is at z = 0.
    assert np.allclose(ours[np.abs(ours) > 1e-9], theirs[np.abs(theirs) > 1e-9], atol=1e-9)
    assert len(ours) == len(theirs) + 1
    assert is_stable(plant, arm, plant.kp, plant.ki, plant.kd)
    assert not is_stable(plant, arm, 5000.0, plant.ki, plant.kd)


def second_order_plant(kp, kd):
    """Continuous PD on a pure inertia, sampled at 100 kHz with no delay or filter."""
    return linear_plant(rate=100_000.0, delay=0.0, viscous=0.0, ki=0.0, kp=kp, kd=kd,
                        derivative_filter=0.0)  # fmt: skip


def analytic(t, J, kp, kd, sign):
    """J·θ'' + kd·θ' + kp·θ = 0 from θ(0) = 1 with θ'(0) chosen by ``sign``:
    e^{−σt}(cos ωd·t + sign·σ/ωd·sin ωd·t)."""
    wn = math.sqrt(kp / J)
    zeta = kd / (2 * math.sqrt(kp * J))
    sigma, wd = zeta * wn, wn * math.sqrt(1 - zeta**2)
    return np.exp(-sigma * t) * (np.cos(wd * t) + sign * sigma / wd * np.sin(wd * t))


# At 100 kHz the sampled loop differs from the continuous one by O(ωn·dt) ≈ 1e-3.
SECOND_ORDER_TOLERANCE = 2e-3


@pytest.mark.parametrize("kp, kd", [(8.0, 0.1), (20.0, 0.05)])
def test_step_response_is_the_analytic_second_order(kp, kd):
    # Derivative on the error (thesis Eq. 1): a step also kicks the velocity by
    # kd·Δr/J, which gives the response 1 − e^{−σt}(cos ωd·t − σ/ωd·sin ωd·t).
    plant = second_order_plant(kp, kd)
    arm = arm_for(plant, MINIBALL, -math.inf, 1.0)
    n = 20_000  # 0.2 s
    step = np.ones(n)
    step[0] = 0.0
    tracked = simulate(step, plant, arm).angle[1:]
    t = np.arange(n - 1) / plant.rate
    expected = 1.0 - analytic(t, arm.inertia, kp, kd, sign=-1)
    assert np.max(np.abs(tracked - expected)) < SECOND_ORDER_TOLERANCE


def test_release_from_an_offset_is_the_textbook_damped_oscillator():
    kp, kd = 8.0, 0.1
    plant = second_order_plant(kp, kd)
    arm = arm_for(plant, MINIBALL, -math.inf, 1.0)

    # At rest at the offset: no derivative of the error at t = 0, so no kick.
    start = LoopState(theta=1.0, last_error=-1.0)
    tracked = simulate(np.zeros(20_000), plant, arm, state=start).angle
    t = np.arange(20_000) / plant.rate
    expected = analytic(t, arm.inertia, kp, kd, sign=+1)
    assert np.max(np.abs(tracked - expected)) < SECOND_ORDER_TOLERANCE
