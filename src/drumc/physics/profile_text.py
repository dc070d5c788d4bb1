"""A one-line text form of profiles, for command-line options.

    PROFILE := TERM ("+" TERM)*
    TERM    := NUMBER                        a constant
             | "curve:" POINT (";" POINT)*   POINT = t,value[,shape]
             | "pulse:" KEY=VALUE ("," KEY=VALUE)*

A point's optional shape ("linear", "step", "exp") shapes the segment that
starts at it.  Pulse keys: period, duty (a fraction, or a percentage ending in
%), amp, phase, start, stop.
"""

from __future__ import annotations

import math

from ..errors import ParameterError
from .profiles import Constant, Curve, Profile, Pulse, Sum

PROFILE_HELP = """profiles (--grip, --gravity, --stiffness, --damping):
  150                                  a constant
  curve:0,0;1.5,0;1.6,180;2,20         breakpoints t,value (linear segments)
  curve:0,150,step;0.5,0               t,value,shape: shape of the segment from this point
                                       (linear, step or exp)
  pulse:period=0.4,duty=5%,amp=189     square pulses (keys: period, duty, amp, phase,
                                       start, stop; duty as a fraction or with %)
  20+pulse:period=0.4,duty=0.05,amp=189   terms joined by + are summed"""

_PULSE_KEYS = {
    "period": "period",
    "duty": "duty",
    "amp": "amplitude",
    "amplitude": "amplitude",
    "phase": "phase",
    "start": "start",
    "stop": "stop",
}


def parse_profile(text: str) -> Profile:
    """Parse the text form; a malformed or out-of-range one is a one-line ParameterError."""
    try:
        terms = [_term(part.strip()) for part in text.split("+")]
    except (ValueError, ParameterError) as error:
        message = error.message if isinstance(error, ParameterError) else str(error)
        raise ParameterError(f"bad profile {text!r}: {message}") from None
    return terms[0] if len(terms) == 1 else Sum(tuple(terms))


def _term(text: str) -> Profile:
    if text.startswith("curve:"):
        return _curve(text[len("curve:") :])
    if text.startswith("pulse:"):
        return _pulse(text[len("pulse:") :])
    try:
        value = float(text)
    except ValueError:
        raise ValueError("expected a number, curve:... or pulse:...") from None
    if not math.isfinite(value):
        raise ValueError(f"a constant must be a finite number, got {text!r}")
    return Constant(value)


def _curve(body: str) -> Curve:
    points, shapes = [], []
    for item in body.split(";"):
        fields = [f.strip() for f in item.split(",")]
        if len(fields) not in (2, 3):
            raise ValueError(f"a curve point is t,value[,shape], got {item!r}")
        points.append((float(fields[0]), float(fields[1])))
        shapes.append(fields[2] if len(fields) == 3 else "linear")
    return Curve(tuple(points), tuple(shapes[:-1]))


def _pulse(body: str) -> Pulse:
    kwargs = {}
    for item in body.split(","):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in _PULSE_KEYS:
            raise ValueError(f"pulse keys are {', '.join(_PULSE_KEYS)}; got {item!r}")
        value = value.strip()
        number = float(value[:-1]) / 100 if value.endswith("%") else float(value)
        kwargs[_PULSE_KEYS[key]] = number
    missing = {"period", "duty", "amplitude"} - kwargs.keys()
    if missing:
        raise ValueError(f"a pulse needs {', '.join(sorted(missing))}")
    return Pulse(**kwargs)
