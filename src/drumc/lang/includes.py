"""A score's ``include "FILE"``: motif libraries such as the shipped PAS rudiments.

An included score file is a library of phrases: it may hold ``motif``,
``anchor`` and further ``include`` lines, nothing that plays or sets the
piece's time.  Its motifs join the including score's as if written there,
each with the anchor in force where it is written in its own file (an
``anchor`` line of a library never changes the including score).  A file is
looked up next to the file that includes it, then among the shipped scores
(``scores/``, so ``include "rudiments/pas40"`` works from any folder); a
file included twice is read once, and a cycle is an error naming the chain.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import DrumcError
from ..program import Anchor
from ..resources import data_dir
from ..sources import read_text
from . import ast
from . import fields as f
from . import options as opt
from .parser import parse_score

_LIBRARY_STATEMENTS = (ast.Motif, ast.Anchor, ast.Include)


@dataclass
class Library:
    """What a score's includes bring: their motifs, the anchor of each, their files."""

    motifs: list[ast.Motif] = field(default_factory=list)
    anchors: dict[int, Anchor] = field(default_factory=dict)  # id(motif) → its anchor
    files: list[str] = field(default_factory=list)


def find_score(name: str, relative_to: Path | None) -> Path:
    """``name`` (``rudiments/pas40``, ``lib.drum``) next to ``relative_to``, else shipped."""
    candidate = name if name.endswith(".drum") else name + ".drum"
    folders = ([relative_to] if relative_to is not None else []) + [data_dir("scores")]
    for folder in folders:
        path = folder / candidate
        if path.is_file():
            return path.resolve()
    raise FileNotFoundError(name)


def read_library(tree: ast.ScoreFile, base_dir: Path | None, errors: list) -> Library:
    """Every file the score ``tree`` includes, depth first; errors go to ``errors``."""
    library = Library()
    _Reader(library, errors).file(tree, base_dir, (), top=True)
    return library


class _Reader:
    def __init__(self, library: Library, errors: list):
        self.library = library
        self.errors = errors
        self.seen: set[str] = set()

    def file(self, tree: ast.ScoreFile, folder: Path | None, stack: tuple, top: bool) -> None:
        mode: Anchor = "start"
        for st in tree.statements:
            if isinstance(st, ast.Include):
                self.include(st, folder, stack)
            elif top:
                continue  # the score's own statements are the resolver's
            elif isinstance(st, ast.Anchor):
                node = ast.Name(st.mode, st.mode_span or st.span)
                mode = self._anchor(node) or mode
            elif isinstance(st, ast.Motif):
                self.library.motifs.append(st)
                self.library.anchors[id(st)] = mode
            elif isinstance(st, ast.UseOrchestra):
                continue  # what it is written for, so it checks alone; the score's is used
            else:
                message = "an included score holds only motif, anchor, orchestra and include lines"
                self.errors.append(f.fail(message, st))

    def _anchor(self, node: ast.Name) -> Anchor | None:
        try:
            return opt.anchor_mode(node, "anchor")
        except DrumcError as error:
            self.errors.append(error)
            return None

    def include(self, st: ast.Include, folder: Path | None, stack: tuple) -> None:
        try:
            path = find_score(st.path, folder)
        except FileNotFoundError:
            where = f"next to {str(folder)!r} and " if folder is not None else ""
            message = f"cannot find score file {st.path!r} (looked {where}in the shipped scores)"
            hint = None
            if st.path.endswith(".orc"):
                hint = 'a score includes score files; it picks its orchestra: orchestra "NAME"'
            self.errors.append(f.fail(message, st, hint))
            return
        key = str(path)
        if key in stack:
            chain = " -> ".join(Path(k).name for k in stack[stack.index(key) :] + (key,))
            self.errors.append(f.fail(f"include cycle: {chain}", st))
            return
        if key in self.seen:
            return  # included twice along different branches: its motifs are already in
        self.seen.add(key)
        try:
            tree = parse_score(read_text(path, "score"), key)
        except DrumcError as error:
            if error.span is None:  # unreadable: said at the include line
                self.errors.append(f.fail(error.message, st))
            else:  # a syntax error or bad byte, at its own line in the included file
                self.errors.extend(getattr(error, "errors", [error]))
            return
        self.library.files.append(key)
        self.file(tree, path.parent, stack + (key,), top=False)
