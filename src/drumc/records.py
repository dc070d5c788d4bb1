"""Fast constructors for the frozen, slotted dataclasses a large score makes per note.

A frozen dataclass's ``__init__`` sets each field through
``object.__setattr__`` looked up by name; a 100k-note score builds a few
million such objects (notes, segments, markers, AST nodes), so the
constructor's own cost shows.  ``maker(cls)`` returns a function taking every
field positionally, in field order, that sets the slots through their own
descriptors: an instance equal to ``cls(...)``, in about half the time.  It
is generated with ``exec``, as ``dataclasses`` generates ``__init__``, and is
only for classes without ``__post_init__`` or ``InitVar`` (checked).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")


def maker(cls: type[T]) -> Callable[..., T]:
    """A positional constructor of ``cls``, every field in order (no defaults)."""
    assert dataclasses.is_dataclass(cls) and "__slots__" in cls.__dict__
    assert not hasattr(cls, "__post_init__")
    names = [f.name for f in dataclasses.fields(cls)]
    namespace: dict[str, Any] = {"_new": object.__new__, "_cls": cls}
    namespace.update({f"_set_{name}": cls.__dict__[name].__set__ for name in names})
    body = "".join(f"    _set_{name}(obj, {name})\n" for name in names)
    source = f"def make({', '.join(names)}):\n    obj = _new(_cls)\n{body}    return obj\n"
    exec(source, namespace)  # noqa: S102  # our own field names, as dataclasses does
    make = namespace["make"]
    make.__qualname__ = f"maker({cls.__name__})"
    return make
