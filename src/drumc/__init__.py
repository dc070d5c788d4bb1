"""drumc: compile drum scores to the 1 kHz motor-angle stream of a robotic drummer."""

__version__ = "0.1.0"
