"""``drumc build SCORE --watch``: rebuild on every save, recomputing only what changed.

One long-lived process keeps, between builds (:mod:`drumc.memo`): the
resolved orchestras (keyed by the bytes of every file they read), every
simulated stroke and every transformed phrase (keyed by the stroke's spec and
the note's stretch, range and reverse), the formatted text of each block of
samples and the rendered audio of each block of time (keyed by the values
that go into them).  A one-note edit therefore re-simulates nothing the
score already played, re-formats only the text blocks and re-renders only the
audio blocks the changed samples and impacts fall in; the whole stream is
still laid out and verified again, since both are cheap and a change may
move everything after it.

Outputs are published as a cold build publishes them (temporary names,
renamed into place under the folder lock), in two sets: first every output
but the slow ones (the plot and the ROS 2 bag), then those and the
manifest.  The manifest comes last, so until it is written its hashes
disagree with the new files and a host sees the set as incomplete, as it
would a build cut short.  A file whose new bytes equal the ones on disk is
not rewritten.  The bytes of every file are those a cold ``drumc build``
with the same options writes.

A version with errors prints them as a build does and leaves the previous
outputs as they are; the session keeps watching.  Ctrl-C (or SIGTERM)
stops it cleanly: a build in progress removes its temporary files, and a
set being renamed into place is finished first (:mod:`drumc.outputs`).
"""

from __future__ import annotations

import json
import os
import sys
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from . import memo
from .assemble import assemble
from .compiler import Compilation
from .errors import DrumcError
from .frontend import load_program
from .outputs import TEMP_PREFIX, staged_files
from .preroll import pre_roll
from .realize import realize
from .render import Options, Renderer
from .render.manifest import sha256
from .render.publish import score_name
from .safety import verify
from .slicing import slice_program, window

INSTALL = "pip install 'drumc[watch]'"
SLOW_OUTPUTS = ("plot", "rosbag")  # published after the others (see the module doc)
STEP_MS = 30  # a burst of file events ends after this long without another
DEBOUNCE_MS = 400  # the longest a burst is collected before rebuilding
POLL_MS = 250  # how often the watcher checks for Ctrl-C and says it is ready
MEMO_MAX_SECONDS = 20 * 60  # longer pieces do not keep text and audio blocks (memory)
TRACE_ENV = "DRUMC_WATCH_TRACE"  # a file to append one JSON line of timings per build


def _watchfiles():
    try:
        import watchfiles
    except ImportError:
        raise DrumcError(f"--watch needs watchfiles, which is not installed: {INSTALL}") from None
    return watchfiles


@dataclass
class Timer:
    """Wall-clock marks of one build, for the summary line and the trace file."""

    start: float = field(default_factory=time.perf_counter)
    marks: dict[str, float] = field(default_factory=dict)
    at: dict[str, float] = field(default_factory=dict)  # time.time() of each mark
    renderers: dict[str, float] = field(default_factory=dict)  # seconds in each renderer

    def mark(self, stage: str) -> None:
        self.marks[stage] = time.perf_counter()
        self.at[stage] = time.time()

    def split(self) -> dict[str, float]:
        """Seconds spent in each stage, in order."""
        out, last = {}, self.start
        for stage, t in self.marks.items():
            out[stage], last = t - last, t
        return out


@dataclass
class Published:
    """What a build put on disk: the files rewritten and those left as they were."""

    rewritten: list[Path] = field(default_factory=list)
    unchanged: list[Path] = field(default_factory=list)


class Session:
    """The state a watch keeps between builds of one score into one folder."""

    def __init__(self, args, chosen: list[Renderer], options: Options):
        self.args = args
        self.score = Path(args.file).resolve()
        self.chosen = chosen
        self.options = options
        self.folder = Path(args.output)
        self.name = score_name(args.file)
        self.memo = memo.Memo()
        self.sources: set[Path] = {self.score}  # every file the last builds read

    # ------------------------------------------------------------ one build
    def rebuild(self) -> bool:
        """Compile and publish once, printing as ``drumc build`` does; True if it built."""
        timer = Timer()
        try:
            with warnings.catch_warnings():
                # Each build reports its own warnings, as a separate process would.
                warnings.simplefilter("default")
                compilation = self._compile(timer)
                published = self._publish(compilation, timer)
        except DrumcError as error:
            self._learn_sources(error)
            print(error.format(), file=sys.stderr, flush=True)
            return False
        except OSError as error:
            where = f" {error.filename!r}" if error.filename else ""
            print(f"error: cannot write{where}: {error.strerror or error}", file=sys.stderr)
            return False
        self.memo.advance()
        self._report(compilation, published, timer)
        return True

    def _compile(self, timer: Timer) -> Compilation:
        program = load_program(self.args.file)
        self.sources |= {Path(s).resolve() for s in program.sources}
        timer.mark("parse-place")
        if self.args.start is not None or self.args.stop is not None:
            # A passage (--from/--to) is re-sliced whole: it is short by nature.
            compilation = slice_program(program, window(program, self.args.start, self.args.stop))
            timer.mark("verify")
            self.memo.blocks = compilation.stream.duration <= MEMO_MAX_SECONDS
            return compilation
        program, phrases = pre_roll(program, realize(program))
        timer.mark("realize")
        assembly = assemble(phrases, program)
        timer.mark("assemble")
        compilation = Compilation(program, phrases, assembly, verify(assembly))
        timer.mark("verify")
        # Pieces too long to keep their output blocks in memory are still re-laid
        # out from kept phrases; only their files are formatted afresh.
        self.memo.blocks = compilation.stream.duration <= MEMO_MAX_SECONDS
        return compilation

    def _learn_sources(self, error: DrumcError) -> None:
        """Watch the files an error points into (an orchestra that failed to load)."""
        for e in getattr(error, "errors", [error]):
            if e.span is not None and not str(e.span.file).startswith("<"):
                self.sources.add(Path(e.span.file).resolve())

    def _publish(self, compilation: Compilation, timer: Timer) -> Published:
        from .commands.build import LOOP_CHANNEL_OUTPUTS, loop_channels
        from .commands.check import warn_resolution
        from .timeline import format_timeline

        if self.args.timeline:
            print(format_timeline(compilation.program, compilation.stream.onsets))
        warn_resolution(compilation)
        options = dict(self.options)
        if any(r.name in LOOP_CHANNEL_OUTPUTS for r in self.chosen):
            options.update(loop_channels(self.args, compilation))
        first = [r for r in self.chosen if not r.last and r.name not in SLOW_OUTPUTS]
        then = [r for r in self.chosen if r not in first]
        published, hashed = Published(), dict[str, Path]()
        self._write_set(compilation, first, options, published, hashed, timer)
        timer.mark("publish")
        if then:
            self._write_set(compilation, then, options, published, hashed, timer)
            timer.mark("plot-bag-manifest")
        return published

    def _write_set(self, compilation, renderers, options, published, hashed, timer) -> None:
        """Stage ``renderers``' files, then rename the changed ones into place.

        hashed: file name → path of each output of this build so far, for the
        manifest (which hashes them, once: ``memo.file_sha256``).
        """
        stream = compilation.stream
        targets: list[Path] = []
        fresh: list[tuple[Path, str]] = []  # (target, sha256) to rename into place
        same: list[tuple[Path, str]] = []  # already there byte for byte

        def unchanged(tmp: Path, target: Path) -> bool:
            keep = target.is_file() and target.stat().st_size == tmp.stat().st_size
            keep = keep and sha256(target) == sha256(tmp)
            (same if keep else fresh).append((target, sha256(tmp)))
            return keep

        with staged_files(self.folder, unchanged) as stage:
            for r in renderers:
                target = self.folder / f"{self.name}{r.suffix}"
                tmp = stage(target)
                extra = {"staged": dict(hashed), "sources": compilation.program.sources}
                began = time.perf_counter()
                r.write(stream, str(tmp), {**options, **extra} if r.last else options)
                timer.renderers[r.name] = time.perf_counter() - began
                hashed[target.name] = tmp
                targets.append(target)
        for target, digest in fresh:  # the renamed file keeps the staged file's hash
            memo.record_sha256(target, digest)
        published.rewritten += [target for target, _ in fresh]
        published.unchanged += [target for target, _ in same]
        for target in targets:
            hashed[target.name] = target

    def _report(self, compilation: Compilation, published: Published, timer: Timer) -> None:
        from .commands.check import summary_line

        print(summary_line(compilation))
        print(f"safety: {compilation.verdict.summary()}")
        for path in published.rewritten:
            print(f"wrote {path}")
        split = timer.split()
        total = sum(split.values())
        stages = ", ".join(f"{stage} {1000 * s:.0f} ms" for stage, s in split.items())
        kept = len(self.chosen) - len(published.rewritten)
        print(
            f"drumc: built in {1000 * total:.0f} ms ({stages}); "
            f"{len(published.rewritten)} written, {kept} unchanged",
            file=sys.stderr,
            flush=True,
        )
        sys.stdout.flush()
        trace = os.environ.get(TRACE_ENV)
        if trace:
            with open(trace, "a", encoding="utf-8") as handle:
                line = {
                    "split": split,
                    "at": timer.at,
                    "renderers": timer.renderers,
                    "written": [p.name for p in published.rewritten],
                }
                handle.write(json.dumps(line) + "\n")

    # ------------------------------------------------------------ watching
    def relevant(self, path: str) -> bool:
        """A saved score or orchestra source this session depends on (or might)."""
        p = Path(path)
        if p.name.startswith(TEMP_PREFIX):
            return False
        return p.resolve() in self.sources or p.suffix == ".orc"

    def folders(self) -> list[str]:
        return sorted({str(s.parent) for s in self.sources if s.parent.is_dir()})

    def snapshot(self) -> dict[Path, bytes | None]:
        """The bytes of every source, to catch a save made while a build ran."""
        return {source: _digest(source) for source in sorted(self.sources)}

    def changed_since(self, snapshot: dict[Path, bytes | None]) -> bool:
        return any(_digest(source) != before for source, before in snapshot.items())


def _digest(path: Path) -> bytes | None:
    try:
        return memo.digest(path.read_bytes())
    except OSError:
        return None


def changes(session: Session, watchfiles) -> Iterator[set[str]]:
    """Sets of relevant changed paths, one per burst of saves; says once when it is ready.

    The watcher is rebuilt only when the set of folders changes (a new include).
    """
    announced = False
    while True:
        folders = session.folders()
        for batch in watchfiles.watch(
            *folders,
            watch_filter=lambda _change, path: session.relevant(path),
            debounce=DEBOUNCE_MS,
            step=STEP_MS,
            rust_timeout=POLL_MS,
            yield_on_timeout=True,
            recursive=False,
        ):
            if not announced:
                count = len(session.sources)
                print(
                    f"drumc: watching {count} file{'s' if count != 1 else ''} (Ctrl-C to stop)",
                    file=sys.stderr,
                    flush=True,
                )
                announced = True
            if batch:
                yield {path for _change, path in batch}
            if session.folders() != folders:
                break


def watch(args, chosen: list[Renderer], options: Options) -> int:
    """Build, then rebuild after every relevant save until Ctrl-C or ``--max-rebuilds``.

    Exit status: 130 after Ctrl-C; with ``--max-rebuilds``, that of the last build.
    """
    watchfiles = _watchfiles()
    session = Session(args, chosen, options)
    previous, memo.ACTIVE = memo.ACTIVE, session.memo
    try:
        return _loop(session, watchfiles, args.max_rebuilds)
    except KeyboardInterrupt:
        print("drumc: stopped watching", file=sys.stderr)
        return 130
    finally:
        memo.ACTIVE = previous


def _loop(session: Session, watchfiles, limit: int | None) -> int:
    before = session.snapshot()
    ok = session.rebuild()
    rebuilds = 0
    stream = changes(session, watchfiles)
    while limit is None or rebuilds < limit:
        if not session.changed_since(before):  # else a save landed during the last build
            _say_changed(next(stream))
        before = session.snapshot()
        ok = session.rebuild()
        rebuilds += 1
    return 0 if ok else 2


def _say_changed(paths: set[str]) -> None:
    names = sorted({Path(p).name for p in paths})
    print(f"drumc: {', '.join(names)} changed, rebuilding", file=sys.stderr, flush=True)
