"""`drumc` entry point: parses arguments and chains the public stage functions.

Each subcommand lives in ``drumc.commands.<name>`` and exposes
``register(subparsers)``, which adds its parser and sets ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import warnings

from . import __version__
from .errors import DrumcError

COMMANDS = (
    "stroke",
    "listen_test",
    "check",
    "build",
    "plot",
    "preview",
    "tune",
    "fit",
    "design",
    "sweep",
    "play",
    "receive",
    "import_midi",
)
# Commands whose module is named otherwise ("import" is a Python keyword).
MODULES = {"import": "import_midi"}


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad option is one line (and exit 2), not the whole usage block."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The command line's parser: with ``argv``, only as much of it as ``argv`` needs."""
    parser = _Parser(
        prog="drumc",
        description="Compile drum scores into the 1 kHz motor-angle stream of a robotic drummer.",
    )
    parser.add_argument("--version", action="version", version=f"drumc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in _needed(argv):
        importlib.import_module(f"drumc.commands.{name}").register(sub)
    return parser


def _needed(argv: list[str] | None) -> tuple[str, ...]:
    """The command modules a parse of ``argv`` needs (all of them when ``argv`` is None).

    Each module imports its own libraries (scipy, matplotlib, the preview's
    plant…), so a command imports only its own: ``drumc check`` starts without
    the fit's or the tuner's.  ``--help`` and a mistyped command get every one,
    so the usage lists them all; ``--version`` needs none.
    """
    if argv is None:
        return COMMANDS
    typed = next((arg for arg in argv if not arg.startswith("-")), None)
    module = None if typed is None else MODULES.get(typed, typed.replace("-", "_"))
    if module in COMMANDS:
        return (module,)
    return () if argv == ["--version"] else COMMANDS


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    # Soft problems (e.g. the audio clip guard) read as drumc messages, not as
    # Python's file:line warning format.
    print(f"drumc: warning: {message}", file=sys.stderr)


def _terminated(signum: int, frame) -> None:
    # SIGTERM (and SIGHUP) unwind like Ctrl-C, so every temporary file is removed
    # and nothing half-written is published.
    print(f"drumc: terminated by {signal.Signals(signum).name}", file=sys.stderr)
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    warnings.showwarning = _show_warning
    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), _terminated)
    argv = sys.argv[1:] if argv is None else argv
    with contextlib.ExitStack() as stack:
        if _simulates_cold(argv):
            from . import forks

            # Forked before the command's imports: scipy loads beside them.
            stack.enter_context(forks.standby(SOLVERS))
        return _run(argv)


# Commands that write no file: their process ends without the interpreter's teardown,
# which for a 100,000-note score spends 0.2 s freeing what the compile built.
NO_TEARDOWN_COMMANDS = ("check",)


def entry() -> None:
    """The ``drumc`` console script: ``main``, then exit."""
    code = main()
    if _command(sys.argv[1:]) in NO_TEARDOWN_COMMANDS:
        import atexit

        atexit._run_exitfuncs()  # what a normal exit would run (weakref finalizers too)
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        os._exit(code)
    sys.exit(code)


# What a cold compile simulates with (drumc.physics.engine.load_solvers).
SOLVERS = "drumc.physics.engine:load_solvers"
SIMULATING_COMMANDS = ("build", "check")


def _simulates_cold(argv: list[str]) -> bool:
    """Whether ``argv`` compiles a score while the stroke cache holds no stroke at all.

    A fresh install or a cleared cache: the library's strokes will all be
    simulated, so the solvers' imports start at once in a standby child
    (``drumc.forks.standby``).  A cache holding anything is taken to be warm:
    a standby would mostly import scipy for nothing.
    """
    if _command(argv) not in SIMULATING_COMMANDS or "--help" in argv or "-h" in argv:
        return False
    try:
        with os.scandir(_cache_folder()) as entries:
            return not any(entry.name.endswith(".npz") for entry in entries)
    except OSError:  # no cache folder yet
        return True


def _command(argv: list[str]) -> str | None:
    """The command ``argv`` names (its first word that is not a flag), before parsing."""
    return next((arg for arg in argv if not arg.startswith("-")), None)


def _cache_folder() -> str:
    """``drumc.cache.cache_dir()``, without importing the cache (and the engine it loads)."""
    import platformdirs

    return os.environ.get("DRUMC_CACHE_DIR") or platformdirs.user_cache_dir("drumc")


def _run(argv: list[str]) -> int:
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except DrumcError as error:
        print(error.format(), file=sys.stderr)
        return error.exit_code
    except BrokenPipeError:
        # The reader went away (`drumc build --timeline | head`): not an error of ours.
        # Before OSError, of which it is one.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as error:
        # The last line of defence (a full disk, a folder removed mid-build):
        # the writers have already removed their temporary files.
        where = f" {error.filename!r}" if error.filename else ""
        print(f"error: cannot write{where}: {error.strerror or error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("drumc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    entry()
