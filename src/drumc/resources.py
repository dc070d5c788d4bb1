"""Where the grammar and the shipped orchestras live, installed or in a checkout."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
_CHECKOUT = _PACKAGE.parent.parent  # src/drumc -> repository root


def data_dir(name: str) -> Path:
    """Folder ``lang``, ``orchestra`` or ``scores``: inside the wheel, else the repository's."""
    installed = _PACKAGE / "_data" / name
    if installed.is_dir():
        return installed
    return _CHECKOUT / name
