"""Output backends, registered by name behind one small interface.

A renderer is ``write(stream, path, options) -> None`` for one output file
``DIR/NAME<suffix>``; ``drumc build`` writes every registered renderer's file
unless flags select a subset (:mod:`drumc.render.publish` stages and
publishes them together).  Renderer modules register themselves on import,
with ``@register``; ``load_all`` imports every module of
``RENDERER_MODULES``, whose order is the order of the outputs (the flags,
``drumc build --help`` and the files written).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..stream import MotorStream

# The manifest comes last: it hashes the files of the others.
RENDERER_MODULES = (
    "stream_text",
    "controller",
    "midi",
    "audio",
    "plot",
    "ros",
    "notation",
    "manifest",
)

# Renderer options by key (``--set KEY=VALUE`` and the audio flags): values are
# whatever the user gave (bool, int, float or str), each renderer reads its own.
Options = dict[str, Any]
Write = Callable[[MotorStream, str, Options], None]


@dataclass(frozen=True)
class Renderer:
    """One output file.

    A renderer with ``last`` is written after every other output of the build,
    with two more options: ``staged`` (file name → the staged path of each
    other output) and ``sources`` (``Program.sources``): the manifest.
    """

    name: str  # flag name, e.g. "midi"
    suffix: str  # output file is DIR/NAME<suffix>, e.g. ".mid"
    help: str
    write: Write
    extra: str | None = None  # pip extra it needs ("plot", "ros"), if any
    options: tuple[str, ...] = ()  # the option keys it reads (checked by `drumc build --set`)
    last: bool = False


RENDERERS: dict[str, Renderer] = {}
BROKEN: dict[str, str] = {}  # renderer module that could not be imported → why


def register(
    name: str,
    suffix: str,
    help: str,
    extra: str | None = None,
    options: tuple[str, ...] = (),
    last: bool = False,
) -> Callable[[Write], Write]:
    def decorator(write: Write) -> Write:
        RENDERERS[name] = Renderer(name, suffix, help, write, extra, options, last)
        return write

    return decorator


def load_all() -> dict[str, Renderer]:
    """Every renderer by name, in ``RENDERER_MODULES`` order.

    A module that cannot be imported is left out and named in ``BROKEN``, so
    the other outputs still work.
    """
    for module in RENDERER_MODULES:
        try:
            importlib.import_module(f"{__name__}.{module}")
        except ImportError as error:
            BROKEN[module] = str(error)
    # Modules register on import, in whatever order commands imported them first.
    order = {f"{__name__}.{module}": i for i, module in enumerate(RENDERER_MODULES)}
    ranked = sorted(RENDERERS.values(), key=lambda r: order.get(r.write.__module__, len(order)))
    return {r.name: r for r in ranked}
