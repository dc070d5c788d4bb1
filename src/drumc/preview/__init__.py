"""Will the real arm play it?  A closed-loop preview of a compiled stream.

The stream is the reference a position loop tracks; this package simulates
that loop on a model of the arm (``plant``), tick by tick (``loop``), and
says per note whether the tracked stick struck the head, how late and how
hard (``report``).  ``feedforward``, ``schedule`` (per-stroke gains, thesis
7.1), ``tune`` and ``lead`` are the ways to make it play better.  See
docs/preview.md.
"""

from .feedforward import feedforward_torque
from .lead import lead_reference
from .loop import Arm, LoopState, Trace, arm_for, simulate
from .plant import Plant, default_plant, default_plant_path, load_plant
from .run import Preview, preview, stick_of
from .schedule import GainFile, Gains, GainTable, gain_schedule, load_gain_file, load_gains

__all__ = [
    "Arm",
    "GainFile",
    "GainTable",
    "Gains",
    "LoopState",
    "Plant",
    "Preview",
    "Trace",
    "arm_for",
    "default_plant",
    "default_plant_path",
    "feedforward_torque",
    "gain_schedule",
    "lead_reference",
    "load_gain_file",
    "load_gains",
    "load_plant",
    "preview",
    "simulate",
    "stick_of",
]
