"""The language stages in one place: parse → resolve → place → solve.

``load_program(path)`` is what the compiler calls; the stage functions are
public so tests and tools can stop at any stage.  The default stroke library
of the RDP (thesis 5.2.1) is an orchestra too, the shipped
``orchestra/rdp.orc``: the single hit, the preparation sigmoid, the
only-gravity, low-to-high and high-to-low families at five dynamic levels
each, plus the constant-grip (Fig. 25) and pulse (Fig. 28) strokes
(``rdp_strokes``, ``stroke``).  A dynamic level is the stick's starting
angle, dropped from rest; see docs/physics.md for the resulting impact speeds.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType

from .errors import DrumcError, ParameterError, did_you_mean, in_source_order, raise_collected
from .lang.parser import parse_orchestra, parse_score
from .lang.resolve import Orchestra, load_orchestra, resolve_orchestra
from .lang.score import ResolvedScore, resolve_score, resolve_score_collecting
from .physics.spec import StrokeSpec
from .place import place
from .program import Program
from .resources import data_dir
from .solve import solve
from .sources import gc_paused, read_text

__all__ = [
    "Orchestra",
    "ResolvedScore",
    "load_orchestra",
    "load_program",
    "parse_orchestra",
    "parse_score",
    "place",
    "program_from_text",
    "rdp_strokes",
    "resolve_orchestra",
    "resolve_score",
    "stroke",
]


def load_program(path: str | os.PathLike, orchestra: Orchestra | None = None) -> Program:
    """Read the score at ``path`` and run parse → resolve → place → solve.

    The score's ``orchestra "name"`` line (default ``rdp``) is looked up next
    to the score, then among the shipped orchestras; ``orchestra`` overrides it.
    """
    path = Path(path)
    return program_from_text(read_text(path, "score"), str(path), orchestra)


def program_from_text(
    text: str, file: str = "<score>", orchestra: Orchestra | None = None
) -> Program:
    """parse → resolve → place → solve for score source text (``file`` names it in errors).

    When resolving finds errors, what did resolve is still placed, so that the
    placement errors (time limits, impossible ``dur=``) come in the same report.
    """
    with gc_paused():
        tree = parse_score(text, file)
        base = None if file.startswith("<") else Path(file).resolve().parent
        score, errors = resolve_score_collecting(tree, orchestra, base)
        program = None
        if score is not None:
            try:
                program = place(score)
                program = solve(program) if not errors else program
            except DrumcError as error:
                errors = in_source_order(errors + getattr(error, "errors", [error]), file)
        raise_collected(errors)
        assert program is not None  # placed whenever nothing failed
        return program


@functools.lru_cache(maxsize=1)
def rdp_strokes() -> Mapping[str, StrokeSpec]:
    """The strokes of the default orchestra ``rdp``, by name, in file order (read once)."""
    return MappingProxyType(load_orchestra(data_dir("orchestra") / "rdp.orc").strokes)


def stroke(name: str) -> StrokeSpec:
    """The library stroke called ``name``; an unknown name suggests the closest ones."""
    strokes = rdp_strokes()
    try:
        return strokes[name]
    except KeyError:
        hint = did_you_mean(name, strokes, list_all=True)
        raise ParameterError(f"unknown stroke {name!r}", hint=hint) from None
