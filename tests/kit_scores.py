"""Kit scores the kit tests share (orchestra/kit.orc: hands R and L, the pedal K)."""

from __future__ import annotations


def groove(orchestra: str = "kit", more: str = "") -> str:
    """Bars 1-3 at 120 bpm in 4/4, anchor start (each stroke begins at its position):
    the right hand on the snare and the hi-hat, the left on the snare and the high tom,
    the pedal on beats 3; ``more``: note lines after them."""
    return f"""\
orchestra "{orchestra}"
tempo 120
meter 4/4
anchor start
i 1:1 single R
i 1:3 single K
i 2:1 single R on=hihat
i 2:2 single L
i 2:3 single K
i 3:1 single L on=tom_hi
{more}"""


def three_heights(first_stroke: str = "single") -> str:
    """The right hand on three drums at three heights (the hi-hat's note played with
    ``first_stroke``), the left on the snare, the pedal on the kick; anchor impact."""
    return f"""\
orchestra "kit"
tempo 100
meter 4/4
origin 0.5s
anchor impact
i 1:1 {first_stroke} R on=hihat
i 1:2 single L
i 1:3 single R on=tom_floor
i 1:4 single K
i 2:1 single R on=crash
i 2:3 single L
"""
