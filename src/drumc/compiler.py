"""The compiler's front door: a score file or a placed Program → a verified MotorStream.

The stages are plain functions (``frontend.load_program``, ``realize.realize``,
``assemble.assemble``, ``safety.verify``); this module only chains them, so a
caller can stop after any stage.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

from .assemble import Assembly, assemble
from .compiled import compile_cached
from .ensemble import KitCompilation, compile_kit
from .errors import ParameterError
from .frontend import load_program
from .preroll import pre_roll
from .program import Program
from .realize import Phrase, Simulator, realize
from .safety import Verdict, verify
from .stream import MotorStream


@dataclass(frozen=True, eq=False)
class Compilation:
    """Everything one compile produced, for commands that report on it."""

    program: Program
    phrases: tuple[Phrase, ...]
    assembly: Assembly
    verdict: Verdict

    @property
    def stream(self) -> MotorStream:
        return self.assembly.stream


def compile_program_full(program: Program, simulate: Simulator | None = None) -> Compilation:
    """realize → assemble → verify; raises the collected errors of the first failing stage."""
    program, phrases = pre_roll(program, realize(program, simulate))
    assembly = assemble(phrases, program)
    return Compilation(program, phrases, assembly, verify(assembly))


def compile_file_full(path: str | os.PathLike) -> Compilation:
    """A single-stick score's compile; a kit score (several arms) is a ParameterError
    naming the commands that take one (``compile_score`` takes both)."""
    program = load_program(path)
    if program.kit is not None:
        raise ParameterError(
            f"{path} plays a kit of {len(program.kit.arms)} arms; this command works on "
            "one stick (drumc build and drumc check take a kit)"
        )
    return compile_program_full(program)


def compile_score(path: str | os.PathLike, cached: bool = False) -> Compilation | KitCompilation:
    """The compile of a score file: one stream, or one per arm for a kit orchestra."""
    return compile_loaded(load_program(path), cached)


def compile_loaded(program: Program, cached: bool = False) -> Compilation | KitCompilation:
    """The compile of a loaded program: one stream, or one per arm for a kit.

    ``cached``: reuse the stored compile of the same program, and store this one
    (:mod:`drumc.compiled`; what the commands do, so a build after a check or an
    import does not compile again).
    """
    stages: Callable[[Program], Compilation | KitCompilation] = (
        compile_kit if program.kit is not None else compile_program_full
    )
    if cached:
        return compile_cached(program, stages)
    return stages(program)


def compile_file(path: str | os.PathLike) -> MotorStream:
    """The verified motor stream of a ``.drum`` score file."""
    return compile_file_full(path).stream
