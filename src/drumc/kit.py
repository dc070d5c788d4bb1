"""A kit: several arms, each a stick on its pivot over the drums it can reach.

An orchestra that declares ``arm`` lines is a kit.  Each arm has its own
stick, its own controller block (rate, scaling, limits) and joint name, and
an ordered list of the drums under it, each at its own height below the
arm's pivot.  The geometry of thesis Eq. 16 then gives every (arm, drum)
pair its own head angle: the stick's tip touches a head ``h`` below the
pivot when

    θ_head = −asin(h / x)

with x the pivot-to-tip distance of the arm's stick.  A drum higher under
the arm (smaller h) is met at a shallower angle; the same drum sits at a
different height under another arm.  Restitution, voice and General MIDI
note belong to the drum, whoever strikes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from .controller import Controller
from .errors import ParameterError
from .physics.spec import BounceStroke, StrokeSpec
from .physics.stick import Drum, Stick

GM_SNARE = 38  # General MIDI acoustic snare: a drum declared without note=
DEFAULT_VOICE = "snare"
# The synthesized voices a drum may take (``voice=``); drumc.render.voices has one row each.
VOICES = ("snare", "tom", "floor_tom", "kick", "hihat_closed", "hihat_open", "ride", "crash")


@dataclass(frozen=True, slots=True)
class Sound:
    """How a drum sounds: its synthesized voice and its General MIDI note (channel 10)."""

    voice: str = DEFAULT_VOICE
    note: int = GM_SNARE


@dataclass(frozen=True, slots=True)
class Reach:
    """One drum under an arm: the drum's own physics with the height under this arm."""

    drum: str
    height: float  # m, pivot above the head

    def physics(self, drum: Drum) -> Drum:
        return replace(drum, height=self.height)


@dataclass(frozen=True, slots=True)
class Arm:
    """A stick on its pivot, its controller (``controller.name`` is the joint name)
    and the drums under it, first the default one."""

    name: str
    stick: Stick
    controller: Controller
    reach: tuple[Reach, ...]

    @property
    def drums(self) -> tuple[str, ...]:
        return tuple(r.drum for r in self.reach)

    def height(self, drum: str) -> float:
        for r in self.reach:
            if r.drum == drum:
                return r.height
        raise KeyError(drum)


@dataclass(frozen=True, eq=False)
class Kit:
    """The arms in declaration order, the drums by name and their sounds."""

    arms: dict[str, Arm]
    drums: dict[str, Drum]
    sounds: dict[str, Sound] = field(default_factory=dict)

    def sound(self, drum: str) -> Sound:
        return self.sounds.get(drum, Sound())

    def head(self, arm: str, drum: str) -> float:
        """The head angle of ``drum`` under ``arm`` (rad), Eq. 16 with the height under the arm."""
        a = self.arms[arm]
        return head_angle(a.stick, a.height(drum))

    def reaching(self, drum: str) -> tuple[str, ...]:
        """The arms that reach ``drum``, in declaration order."""
        return tuple(name for name, arm in self.arms.items() if drum in arm.drums)

    def drum_under(self, arm: str, drum: str) -> Drum:
        return self.arms[arm].reach[self.arms[arm].drums.index(drum)].physics(self.drums[drum])

    @property
    def several(self) -> bool:
        """Whether stream outputs are per arm (``NAME.ARM.*``): more than one arm."""
        return len(self.arms) > 1


def head_angle(stick: Stick, height: float) -> float:
    """θ_head = −asin(h/x), rad (thesis Eq. 16); an unreachable head is a ParameterError."""
    if not 0 < height < stick.pivot:
        raise ParameterError(
            f"a drum {height:g} m below the pivot cannot be reached by a stick "
            f"{stick.pivot:g} m from pivot to tip"
        )
    return -math.asin(height / stick.pivot)


def for_arm(spec: StrokeSpec, kit: Kit, arm: str, drum: str) -> StrokeSpec:
    """``spec`` played by ``arm`` on ``drum``: the arm's stick, the drum at its height
    under the arm.  Strokes without a stick (a preparation sigmoid, the oscillator)
    are the same for every arm."""
    if not isinstance(spec, BounceStroke):
        return spec
    return replace(spec, stick=kit.arms[arm].stick, drum=kit.drum_under(arm, drum))
