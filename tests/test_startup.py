"""Start-up: a command imports only what it uses (issue 15, cold start).

Each check runs a fresh interpreter and reads ``sys.modules`` after the
command: the libraries a command does not need must not be there.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from drumc import cli

ROOT = Path(__file__).resolve().parent.parent
ALIVE = ROOT / "scores" / "alive.drum"
# drumc.fit is not here: its designer is the ornament stage of every compile
# (drumc.ornament), and it imports scipy only when it designs.
HEAVY = ("scipy", "matplotlib", "mido", "soundfile", "rosbags", "drumc.preview")


def _modules_after(*argv: str) -> set[str]:
    """The top-level and drumc modules imported by ``drumc ARGV`` in a fresh interpreter."""
    code = (
        "import contextlib, io, json, sys\n"
        "from drumc.cli import main\n"
        "out, err = io.StringIO(), io.StringIO()\n"
        "with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):\n"
        "    try:\n"
        f"        code = main({list(argv)!r})\n"
        "    except SystemExit as exit:  # --version exits from argparse\n"
        "        code = exit.code\n"
        "assert code == 0, code\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    return set(json.loads(done.stdout))


def _loaded(modules: set[str], name: str) -> bool:
    return any(m == name or m.startswith(name + ".") for m in modules)


def test_version_imports_no_command_and_no_heavy_library():
    modules = _modules_after("--version")
    assert not _loaded(modules, "drumc.commands")
    assert not any(_loaded(modules, name) for name in (*HEAVY, "numpy", "lark"))


def test_check_of_a_cached_score_imports_none_of_the_heavy_libraries():
    _modules_after("check", str(ALIVE))  # fills the stroke cache (simulating needs scipy)
    modules = _modules_after("check", str(ALIVE))
    assert [name for name in HEAVY if _loaded(modules, name)] == []
    assert {"drumc.commands.check"} <= modules and "drumc.commands.build" not in modules


@pytest.mark.parametrize(
    "argv, needed",
    [
        (["check", "x.drum"], ("check",)),
        (["listen-test", "export", "p.toml", "-o", "d"], ("listen_test",)),
        (["import", "g.mid", "-o", "g.drum"], ("import_midi",)),
        (["--version"], ()),
        (["--help"], cli.COMMANDS),
        (["bogus"], cli.COMMANDS),
        ([], cli.COMMANDS),
    ],
)
def test_the_parser_registers_the_named_command_only(argv, needed):
    assert cli._needed(argv) == needed


def test_a_mistyped_command_still_lists_every_command():
    done = subprocess.run(
        [sys.executable, "-m", "drumc.cli", "chek"], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 2
    for name in ("check", "build", "listen-test", "sweep"):
        assert f"'{name}'" in done.stderr
