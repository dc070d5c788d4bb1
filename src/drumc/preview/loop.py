"""The closed loop, tick by tick: PID → saturation → delay → motor, stick, friction, head.

One tick of length dt = 1/rate, in this order:

1. the encoder reads the stick angle θ, rounded to the nearest count;
2. the error e = r − θ̂ feeds a PID (thesis Eq. 1: u = kp·e + kd·ė, plus
   ki·∫e): the integral is kept as a torque, so a gain change is bumpless;
   the derivative of the error passes a first-order filter (time constant
   ``derivative_filter``, backward Euler); the feedforward torque is added;
3. the command is clipped to the stick torque limit; while it is clipped,
   the integral does not grow in the direction that clipped it (anti-windup
   by clamping);
4. the command reaches the stick ``delay_ticks`` later, constant over its tick
   (a zero-order hold);
5. the stick, J·θ'' = τ − b·θ' − τc·sign(θ') − m·g·k·cos θ, is advanced over
   the tick exactly for the linear part (the zero-order-hold solution with
   viscous friction), with gravity and Coulomb friction held at their values
   at the start of the tick; a stick that Coulomb friction stops, and can
   hold against the drive, stays put;
6. if the stick would pass the drumhead moving down, it strikes it at the
   crossing time inside the tick and leaves with −c times its speed (thesis
   Eq. 17); one that would strike again within the same tick rests on it.
   An arm of a kit plays several drums at several heights: a head schedule
   (``HeadChange``) moves the head, and its c, to each note's drum from the
   tick the note begins.

The loop runs over plain Python floats: numpy scalars in a per-tick loop
cost ten times more.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..physics.stick import STANDARD_GRAVITY, Stick
from .plant import Plant

# Errors beyond this (rad), or not finite, mean the loop has diverged.
UNSTABLE_ERROR = 10.0
# Contacts slower than this (rad/s) are resting contact, not a stroke anyone hears:
# the stroke engine's own threshold (BounceStroke.rest_threshold).
MIN_IMPACT_SPEED = 0.05


@dataclass(frozen=True, slots=True)
class Arm:
    """What the loop needs beyond the plant: the whole inertia, gravity, the head.

    inertia: kg·m² about the stick's axis (rotor and mount reflected, plus the
    stick's Eq. 11); gravity_torque: m·g·k, N·m (the pull is −m·g·k·cos θ);
    head: rad (−inf: no head); restitution: the head's c.
    """

    inertia: float
    gravity_torque: float
    head: float = -math.inf
    restitution: float = 1.0


def arm_for(plant: Plant, stick: Stick, head: float, restitution: float) -> Arm:
    """The arm of ``plant`` holding ``stick`` above a head at ``head`` rad."""
    return Arm(
        inertia=plant.reflected_inertia + stick.inertia,
        gravity_torque=stick.mass * STANDARD_GRAVITY * stick.com,
        head=head,
        restitution=restitution,
    )


@dataclass(frozen=True, slots=True)
class LoopState:
    """Everything the loop carries from one tick to the next.

    pending: the commands issued but not yet delivered, oldest first
    (``delay_ticks`` of them).
    """

    theta: float
    omega: float = 0.0
    integral: float = 0.0
    derivative: float = 0.0
    last_error: float = 0.0
    pending: tuple[float, ...] = ()


def resting_state(
    theta: float, plant: Plant, arm: Arm, ki: float, feedforward: bool = False
) -> LoopState:
    """The loop holding the stick still at ``theta``: the commands in flight hold it
    against gravity, and so does the integral (unless feedforward does, or ki = 0)."""
    hold = arm.gravity_torque * math.cos(theta) if plant.gravity else 0.0
    integral = hold if ki > 0 and not feedforward else 0.0
    return LoopState(theta, integral=integral, pending=(hold,) * plant.delay_ticks)


@dataclass(frozen=True, eq=False)
class Trace:
    """A simulated run of ``len(angle)`` ticks (fewer than asked if it diverged).

    angle, velocity: (n,) the stick at each tick, rad and rad/s; torque: (n,)
    N·m the motor delivered to the stick during the tick; saturated: (n,) bool,
    the command issued at the tick was clipped; impact_times: (k,) s from the
    start, impact_speeds: (k,) rad/s, of every strike on the head.
    """

    angle: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray
    saturated: np.ndarray
    impact_times: np.ndarray
    impact_speeds: np.ndarray
    rate: float
    unstable: bool
    state: LoopState


@dataclass(frozen=True, slots=True)
class HeadChange:
    """From tick ``tick`` on, the head is at ``head`` rad with restitution ``restitution``."""

    tick: int
    head: float
    restitution: float


@dataclass(frozen=True, slots=True)
class GainChange:
    """From tick ``tick`` on, the PID gains are kp, ki, kd."""

    tick: int
    kp: float
    ki: float
    kd: float


def simulate(
    reference: np.ndarray,
    plant: Plant,
    arm: Arm,
    feedforward: np.ndarray | None = None,
    gains: list[GainChange] | None = None,
    state: LoopState | None = None,
    start_time: float = 0.0,
    heads: list[HeadChange] | None = None,
) -> Trace:
    """The loop tracking ``reference`` (n,) rad, one sample per loop tick.

    feedforward: (n,) N·m to deliver to the stick at each tick (issued
    ``delay_ticks`` earlier); gains: a gain schedule (default: the plant's);
    state: where the loop starts (default: at rest on the first sample);
    start_time: the time of tick 0, s, for the impact times; heads: a head
    schedule (default: the arm's one head throughout).
    """
    ref = np.asarray(reference, dtype=float)
    d = plant.delay_ticks
    if state is None:
        state = LoopState(theta=float(ref[0]) if len(ref) else 0.0, pending=(0.0,) * d)
    if len(state.pending) != d:
        raise ValueError(f"state carries {len(state.pending)} pending commands, the loop {d}")
    ff = _issued(feedforward, len(ref), d)
    changes = sorted(gains or [], key=lambda c: c.tick)
    if not changes or changes[0].tick > 0:
        changes.insert(0, GainChange(0, plant.kp, plant.ki, plant.kd))
    k = _constants(plant, arm)
    moves = sorted(heads or [], key=lambda h: h.tick)
    if not moves or moves[0].tick > 0:
        moves.insert(0, HeadChange(0, arm.head, arm.restitution))
    if not plant.contact:
        moves = [HeadChange(0, -math.inf, arm.restitution)]
    out = _run(ref.tolist(), ff, changes, k, state, moves)
    angle, velocity, torque, saturated, times, speeds, unstable, final = out
    return Trace(
        angle=np.array(angle),
        velocity=np.array(velocity),
        torque=np.array(torque),
        saturated=np.frombuffer(bytes(saturated), dtype=bool).copy(),
        impact_times=start_time + np.array(times, dtype=float),
        impact_speeds=np.array(speeds, dtype=float),
        rate=plant.rate,
        unstable=unstable,
        state=final,
    )


def _issued(feedforward: np.ndarray | None, n: int, delay: int) -> list[float]:
    """The feedforward to issue at each tick: what must arrive ``delay`` ticks later."""
    if feedforward is None:
        return [0.0] * n
    ff = np.asarray(feedforward, dtype=float)
    if ff.shape != (n,):
        raise ValueError(f"feedforward has shape {ff.shape}, the reference ({n},)")
    if delay and n:
        ff = np.concatenate([ff[delay:], np.full(min(delay, n), ff[-1])])
    return ff.tolist()


def _constants(plant: Plant, arm: Arm) -> dict:
    """Per-tick coefficients: the exact zero-order-hold step of J·θ'' = f − b·θ'."""
    dt = 1.0 / plant.rate
    J, b = arm.inertia, plant.viscous
    if b > 0:
        beta = b / J
        decay = math.exp(-beta * dt)
        k_theta_omega = (1.0 - decay) / beta
        k_theta_force = (dt - k_theta_omega) / b
        k_omega_force = (1.0 - decay) / b
    else:
        decay, k_theta_omega = 1.0, dt
        k_theta_force, k_omega_force = dt * dt / (2 * J), dt / J
    return {
        "dt": dt,
        "limit": plant.stick_torque_limit if plant.saturation else math.inf,
        "quantum": plant.resolution if plant.quantization else 0.0,
        "coulomb": plant.coulomb if plant.coulomb_friction else 0.0,
        "gravity": -arm.gravity_torque if plant.gravity else 0.0,
        "head": arm.head if plant.contact else -math.inf,
        "c": arm.restitution,
        "J": J,
        "b": b,
        "filter": plant.derivative_filter,
        "step": (decay, k_theta_omega, k_theta_force, k_omega_force),
    }


def _run(ref: list, ff: list, changes: list, k: dict, state: LoopState, heads: list):  # noqa: C901
    n = len(ref)
    dt, limit, tc, tg = k["dt"], k["limit"], k["coulomb"], k["gravity"]
    quantum = k["quantum"]
    inv_quantum = 1.0 / quantum if quantum else 0.0
    decay, k_tw, k_tf, k_wf = k["step"]
    keep = k["filter"] / (k["filter"] + dt)
    gain_d = 1.0 / (k["filter"] + dt)
    floor, cos = math.floor, math.cos
    th, w = state.theta, state.omega
    ui, dv, ep = state.integral, state.derivative, state.last_error
    buf = list(state.pending)
    size, slot = len(buf), 0
    angle, vel, torque = [0.0] * n, [0.0] * n, [0.0] * n
    saturated = bytearray(n)
    times: list[float] = []
    speeds: list[float] = []
    unstable = False
    ci, next_change = 0, changes[0].tick
    kp = ki_dt = kd = 0.0
    hi, next_head, head = 0, heads[0].tick, heads[0].head
    for i in range(n):
        if i == next_head:
            head, k["head"], k["c"] = heads[hi].head, heads[hi].head, heads[hi].restitution
            hi += 1
            next_head = heads[hi].tick if hi < len(heads) else -1
        if i == next_change:
            change = changes[ci]
            kp, ki_dt, kd = change.kp, change.ki * dt, change.kd
            ci += 1
            next_change = changes[ci].tick if ci < len(changes) else -1
        angle[i] = th
        vel[i] = w
        e = ref[i] - (quantum * floor(th * inv_quantum + 0.5) if quantum else th)
        if not -UNSTABLE_ERROR < e < UNSTABLE_ERROR:
            unstable, n = True, i
            break
        dv = keep * dv + gain_d * (e - ep)
        ep = e
        ui_next = ui + ki_dt * e
        u = kp * e + ui_next + kd * dv + ff[i]
        if u > limit:
            u = limit
            saturated[i] = 1
            if e > 0:
                ui_next = ui
        elif u < -limit:
            u = -limit
            saturated[i] = 1
            if e < 0:
                ui_next = ui
        ui = ui_next
        if size:
            tau = buf[slot]
            buf[slot] = u
            slot += 1
            if slot == size:
                slot = 0
        else:
            tau = u
        torque[i] = tau
        drive = tau + tg * cos(th) if tg else tau
        f = drive
        if tc:
            if w == 0.0:
                if -tc <= drive <= tc:
                    continue  # held by friction
                f -= tc if drive > 0 else -tc
            else:
                f -= tc if w > 0 else -tc
        th_next = th + k_tw * w + k_tf * f
        w_next = decay * w + k_wf * f
        if tc and w_next * w < 0 and -tc <= drive <= tc:
            w_next = 0.0  # friction stopped it within the tick, and holds it
        if th_next < head:
            th_next, w_next, t_hit, v_hit = _strike(th, w, f, k)
            if v_hit >= MIN_IMPACT_SPEED:
                times.append(i * dt + t_hit)
                speeds.append(v_hit)
        th, w = th_next, w_next
    pending = tuple(buf[slot:] + buf[:slot])
    final = LoopState(th, w, ui, dv, ep, pending)
    return angle[:n], vel[:n], torque[:n], saturated[:n], times, speeds, unstable, final


def _strike(th: float, w: float, f: float, k: dict) -> tuple[float, float, float, float]:
    """A tick that reaches the head: (θ, θ' at the tick's end, impact time, impact speed).

    Within the tick the acceleration is taken as constant for locating the
    crossing (the viscous term changes it by b·dt/J ≈ 0.2 % per tick).
    """
    head, dt, J, b, c = k["head"], k["dt"], k["J"], k["b"], k["c"]
    above = max(th - head, 0.0)
    a = (f - b * w) / J
    disc = w * w - 2.0 * a * above
    root = -w + math.sqrt(disc) if disc >= 0 else 0.0
    t = 2.0 * above / root if root > 0 else 0.0
    t = min(max(t, 0.0), dt)
    v = w + a * t
    if v >= 0:
        return head, 0.0, t, 0.0  # touching the head without moving into it: resting
    rebound = -c * v
    h = dt - t
    a_up = (f - b * rebound) / J
    th_end = head + rebound * h + 0.5 * a_up * h * h
    if th_end < head:
        return head, 0.0, t, -v
    return th_end, rebound + a_up * h, t, -v
