"""Orchestra declarations of a kit: ``arm`` lines and the sound of each ``drum``.

``arm NAME stick=STICK controller=CONTROLLER joint=JOINT drums=[DRUM HEIGHT, …]``
puts a stick on its own pivot, with its own controller block, over the
drums it reaches (the first is the default of a note on that arm); a drum
written without a height keeps the height of its declaration.  A ``drum``
line may add ``voice=NAME`` and ``note=N`` (its General MIDI note).
"""

from __future__ import annotations

import dataclasses

from ..controller import Controller
from ..errors import DrumcError, did_you_mean
from ..kit import VOICES, Arm, Kit, Reach, Sound, head_angle
from ..physics.stick import MINIBALL
from . import ast
from . import fields as f

SOUND_KEYS = ("voice", "note")
ARM_KEYS = ("stick", "controller", "joint", "drums")


def sound(args: tuple[ast.Arg, ...], base: Sound | None, ctx: f.Context) -> Sound:
    """A drum's voice and GM note from its ``voice=`` and ``note=`` (else its parent's)."""
    values = {}
    for arg in args:
        if arg.key == "voice":
            values["voice"] = f.choice(VOICES)(arg.value, "voice", ctx)
        else:
            number = f.whole(arg.value, "note", ctx)
            if not 0 <= number <= 127:
                raise f.fail(f"a MIDI note is in 0..127, got {number}", arg)
            values["note"] = number
    return dataclasses.replace(base or Sound(), **values)


def arm(st: ast.Decl, args: dict, ctx: f.Context, controllers: dict) -> Arm:
    for key, arg in args.items():
        if key not in ARM_KEYS:
            raise f.fail(f"an arm has no field {key!r}", arg, did_you_mean(key, ARM_KEYS))
    if "drums" not in args:
        raise f.fail(f"arm {st.name!r} needs drums=[DRUM HEIGHT, ...]: the drums it reaches", st)
    stick = _named(args.get("stick"), ctx.sticks, "stick", MINIBALL)
    controller = _named(args.get("controller"), controllers, "controller", None)
    if controller is None:
        controller = _only(controllers, st)
    joint = args.get("joint")
    name = st.name if joint is None else _name(joint, "joint")
    reach = _reach(args["drums"], stick, ctx)
    return Arm(st.name, stick, dataclasses.replace(controller, name=name), reach)


def _name(arg: ast.Arg, what: str) -> str:
    if not isinstance(arg.value, ast.Name):
        raise f.fail(f"{what}= takes a name", arg)
    return arg.value.name


def _named(arg: ast.Arg | None, table: dict, kind: str, default):
    if arg is None:
        return default
    name = _name(arg, kind)
    if name not in table:
        raise f.fail(f"unknown {kind} {name!r}", arg.value, did_you_mean(name, table))
    return table[name]


def _only(controllers: dict, st: ast.Decl) -> Controller:
    if len(controllers) > 1:
        raise f.fail(
            f"the orchestra declares several controllers; "
            f"give arm {st.name!r} one with controller=",
            st,
        )
    return next(iter(controllers.values()), Controller())


def _reach(arg: ast.Arg, stick, ctx: f.Context) -> tuple[Reach, ...]:
    """``drums=[snare 7cm, hihat, …]``: each drum at its height under the arm."""
    value = arg.value
    if not isinstance(value, ast.ListValue) or not value.items:
        raise f.fail("drums= is a list, e.g. drums=[snare 7cm, hihat 5cm]", arg)
    reach: list[Reach] = []
    for item in value.items:
        name, *rest = item.items
        if not isinstance(name, ast.Name) or len(rest) > 1:
            raise f.fail("each drum of an arm is written NAME or NAME HEIGHT", item)
        if name.name not in ctx.drums:
            raise f.fail(f"unknown drum {name.name!r}", name, did_you_mean(name.name, ctx.drums))
        if any(r.drum == name.name for r in reach):
            raise f.fail(f"drum {name.name!r} is listed twice", name)
        height = (
            f.quantity(rest[0], "length", "height", ctx) if rest else ctx.drums[name.name].height
        )
        try:
            head_angle(stick, height)
        except DrumcError as error:
            raise f.at(rest[0] if rest else name, error) from None
        reach.append(Reach(name.name, height))
    return tuple(reach)


def kit_of(arms: dict[str, Arm], drums: dict, sounds: dict[str, Sound]) -> Kit | None:
    """The orchestra's kit, or None when it declares no arm (a single-stick orchestra)."""
    if not arms:
        return None
    used = {d for a in arms.values() for d in a.drums}
    # Declaration order, not the set's (which changes from run to run with string hashing).
    return Kit(
        dict(arms),
        {d: drum for d, drum in drums.items() if d in used},
        {d: s for d, s in sounds.items() if d in used},
    )


# ---------------------------------------------------------------- scores
NOTE_ARM_KEYS = ("arm", "on")


def note_arm(st, args: dict, kit: Kit | None) -> tuple[dict, str | None, str | None]:
    """(other args, arm, drum) of a note: ``R``/``L`` (any arm's name as a flag) or
    ``arm=NAME``, and ``on=DRUM``; None where the note leaves it to drumc.

    A carried arm (``.``) gives way to one written on the line.
    """
    if kit is None and "arm" not in args and "on" not in args:
        return args, None, None  # a single-stick score's note: the common case, quickly
    flags = [k for k, a in args.items() if a.value is None and kit and k in kit.arms]
    keys = [k for k in ("arm", "on") if k in args] + flags
    if not keys:
        return args, None, None
    if kit is None:
        raise f.fail(
            "the orchestra declares no arms: arm= and on= need a kit orchestra", args[keys[0]]
        )
    written = {a.key for a in st.args}
    named = [k for k in flags + ["arm"] if k in args]
    if len(named) > 1:
        named = [k for k in named if k in written] or named
    if len(named) > 1:
        raise f.fail(
            "a note is played by one arm: give one of " + ", ".join(named), args[named[-1]]
        )
    rest = {k: a for k, a in args.items() if k not in keys}
    arm_name = _arm_of(args[named[0]], kit) if named else None
    drum = _drum_of(args["on"], kit, arm_name) if "on" in args else None
    return rest, arm_name, drum


def _arm_of(arg: ast.Arg, kit: Kit) -> str:
    if arg.value is None:
        return str(arg.key)
    name = _name(arg, "arm")
    if name not in kit.arms:
        raise f.fail(
            f"unknown arm {name!r}", arg.value, did_you_mean(name, kit.arms, list_all=True)
        )
    return name


def _drum_of(arg: ast.Arg, kit: Kit, arm_name: str | None) -> str:
    name = _name(arg, "on")
    if name not in kit.drums:
        raise f.fail(
            f"unknown drum {name!r}", arg.value, did_you_mean(name, kit.drums, list_all=True)
        )
    if arm_name is not None and name not in kit.arms[arm_name].drums:
        reach = ", ".join(kit.arms[arm_name].drums)
        others = " or ".join(kit.reaching(name))
        raise f.fail(
            f"arm {arm_name!r} cannot reach drum {name!r} (it reaches {reach})",
            arg.value,
            f"play it with {others}",
        )
    return name


def rest_arm(args: tuple[ast.Arg, ...], kit: Kit | None) -> tuple[tuple[ast.Arg, ...], str | None]:
    """(other args, arm) of a rest: one arm (``R``, ``arm=R``), or None for every arm."""
    picked = [a for a in args if a.key == "arm" or (a.value is None and kit and a.key in kit.arms)]
    if not picked:
        return args, None
    if kit is None:
        raise f.fail("the orchestra declares no arms: a rest cannot name one", picked[0])
    if len(picked) > 1:
        raise f.fail("a rest names at most one arm (without one it holds every arm)", picked[1])
    return tuple(a for a in args if a is not picked[0]), _arm_of(picked[0], kit)
