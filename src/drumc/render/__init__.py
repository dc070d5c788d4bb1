"""Output backends, registered by name behind one small interface.

A renderer is ``write(stream, path, options) -> None`` for one output file;
``drumc build`` writes every registered renderer's file unless flags select a
subset.  Renderer modules register themselves on import (see ``load_all``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from ..stream import MotorStream

RENDERER_MODULES = ("controller", "midi", "audio", "plot", "ros")


@dataclass(frozen=True)
class Renderer:
    name: str  # flag name, e.g. "midi"
    suffix: str  # output file is DIR/NAME<suffix>, e.g. ".mid"
    help: str
    write: Callable[[MotorStream, str, dict], None]
    extra: str | None = None  # pip extra it needs ("plot", "ros"), if any
    options: tuple[str, ...] = ()  # the option keys it reads (checked by `drumc build --set`)


RENDERERS: dict[str, Renderer] = {}


def register(
    name: str, suffix: str, help: str, extra: str | None = None, options: tuple[str, ...] = ()
):
    def decorator(write):
        RENDERERS[name] = Renderer(name, suffix, help, write, extra, options)
        return write

    return decorator


def load_all() -> dict[str, Renderer]:
    for module in RENDERER_MODULES:
        importlib.import_module(f"{__name__}.{module}")
    return RENDERERS
