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
renamed into place under the folder lock), in three sets: first the files
a host plays and a composer listens to, then the slow ones (the .mat, the
plot and the ROS 2 bag), then the manifest alone.  The manifest comes last,
so until it is written its hashes disagree with the new files and a host
sees the set as incomplete, as it would a build cut short.  The renderers
of a set run concurrently (:mod:`drumc.parallel`); a file whose new bytes
equal the ones on disk is not rewritten, and the hashes the manifest needs
are computed while the second set renders.  The bytes of every file are
those a cold ``drumc build`` with the same options writes.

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

import numpy as np

from . import memo, parallel
from .assemble import assemble
from .compiler import Compilation
from .ensemble import KitCompilation, compile_kit
from .errors import DrumcError
from .frontend import load_program
from .outputs import TEMP_PREFIX, wait_freed
from .preroll import pre_roll
from .realize import realize
from .render import Options, Renderer
from .render.manifest import sha256
from .render.publish import score_name
from .safety import verify
from .slicing import slice_program, window
from .sources import gc_release

INSTALL = "pip install 'drumc[watch]'"
# Published after the others (see the module doc).
SECOND_SET = ("mat", "plot", "rosbag", "notation")
STEP_MS = 10  # a burst of file events ends after this long without another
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
    cpu_start: float = field(default_factory=time.process_time)
    marks: dict[str, float] = field(default_factory=dict)
    at: dict[str, float] = field(default_factory=dict)  # time.time() of each mark
    cpu: dict[str, float] = field(default_factory=dict)  # CPU seconds (all threads) to each mark
    renderers: dict[str, float] = field(default_factory=dict)  # seconds in each renderer

    def mark(self, stage: str) -> None:
        self.marks[stage] = time.perf_counter()
        self.at[stage] = time.time()
        self.cpu[stage] = time.process_time() - self.cpu_start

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
        self.pool = parallel.pool()
        self.costs: dict[str, float] = {}  # seconds each renderer took in the last build
        self.arm_keys: dict[str, bytes] = {}  # a kit's arms as last published (_arm_key)

    # ------------------------------------------------------------ one build
    def rebuild(self) -> bool:
        """Compile and publish once, printing as ``drumc build`` does; True if it built."""
        timer = Timer()
        try:
            with warnings.catch_warnings():
                # Each build reports its own warnings, as a separate process would.
                warnings.simplefilter("default")
                compilation = self._compile(timer)
                try:
                    published = self._publish(compilation, timer)
                finally:
                    wait_freed()  # old files go while the later sets render; gone when reported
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

    def _compile(self, timer: Timer) -> Compilation | KitCompilation:
        program = load_program(self.args.file)
        self.sources |= {Path(s).resolve() for s in program.sources}
        timer.mark("parse-place")
        if program.kit is not None and self.args.start is None and self.args.stop is None:
            kit = compile_kit(program)  # strokes and phrases kept as for one stick
            timer.mark("verify")
            self.memo.blocks = kit.stream.duration <= MEMO_MAX_SECONDS
            return kit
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

    def _publish(self, compilation: Compilation | KitCompilation, timer: Timer) -> Published:
        from .commands.build import LOOP_CHANNEL_OUTPUTS, loop_channels
        from .commands.check import warn_resolution
        from .timeline import format_timeline

        if self.args.timeline:
            print(format_timeline(compilation.program, compilation.stream.onsets))
        warn_resolution(compilation)
        if isinstance(compilation, KitCompilation):
            return self._publish_kit(compilation, timer)
        options = dict(self.options, program=compilation.program)
        if any(r.name in LOOP_CHANNEL_OUTPUTS for r in self.chosen):
            options.update(loop_channels(self.args, compilation))
        first = [r for r in self.chosen if not r.last and r.name not in SECOND_SET]
        second = [r for r in self.chosen if not r.last and r not in first]
        last = [r for r in self.chosen if r.last]
        published, hashing = Published(), []
        for renderers, stage in ((first, "publish"), (second, "second-set")):
            if renderers:
                rewritten = self._write_set(compilation, renderers, options, published, timer)
                timer.mark(stage)
                if last:  # the manifest hashes every output: new ones are hashed meanwhile
                    hashing += [self.pool.submit(sha256, target) for target in rewritten]
        if last:
            parallel.wait_all(hashing)
            outputs = {self._target(r).name: self._target(r) for r in first + second}
            extra = {"staged": outputs, "sources": compilation.program.sources}
            self._write_set(compilation, last, {**options, **extra}, published, timer)
            timer.mark("manifest")
        return published

    def _publish_kit(self, compilation: KitCompilation, timer: Timer) -> Published:
        """A kit's files (per arm, and kit-wide) in one set, as a cold build writes them,
        but for the arms whose stream this edit left as it was: their own files stay as
        they are on disk (the kit-wide files and the manifest are written anew)."""
        from .commands.build import LOOP_CHANNEL_OUTPUTS, arm_name, loop_channels
        from .render.arms import KIT_WIDE, arm_file_name, write_kit_outputs

        loops = any(r.name in LOOP_CHANNEL_OUTPUTS for r in self.chosen)

        def arm_options(arm) -> dict:
            return loop_channels(self.args, arm, arm_name(compilation, arm)) if loops else {}

        kit = compilation.program.kit
        assert kit is not None
        per_arm = [r for r in self.chosen if not r.last and r.name not in KIT_WIDE]

        def own_files(arm: str) -> list[Path]:
            names = (arm_file_name(self.name, arm, r.suffix, kit.several) for r in per_arm)
            return [self.folder / name for name in names]

        keys = {arm: self._arm_key(c) for arm, c in compilation.arms.items()}
        keep = frozenset(
            arm
            for arm, key in keys.items()
            if self.arm_keys.get(arm) == key and all(f.is_file() for f in own_files(arm))
        )
        self.arm_keys = {}  # until the set is published: a failed write keeps nothing
        folder, options = self.folder, dict(self.options, program=compilation.program)
        written = write_kit_outputs(
            compilation, self.chosen, folder, self.name, options, arm_options, keep
        )
        self.arm_keys = keys
        timer.mark("publish")
        return Published(rewritten=written, unchanged=[f for a in keep for f in own_files(a)])

    def _arm_key(self, arm) -> bytes:
        """A digest of everything an arm's own files are made of: its samples, impacts,
        markers, clock and controller, and the plant and gain files the CSV and .mat
        read (``loop_channels``)."""
        stream, onsets, tempo = arm.stream, arm.stream.onsets, arm.stream.tempo_map
        samples = [
            part
            for block in stream.blocks()
            for part in (block.angles, block.grip if block.grip is not None else np.zeros(0))
        ]
        columns = (onsets.times, onsets.speeds, onsets.notes, onsets.rebounds, onsets.restitutions)
        clock = None if tempo is None else (tempo.origin, tempo.points, tempo.meters)
        described = (stream.name, stream.head, stream.controller, clock, stream.markers)
        files = [
            Path(p).read_bytes() if Path(p).is_file() else p
            for p in (self.args.plant, stream.controller.plant, self.args.gains)
            if p
        ]
        arrays = (np.asarray(a).tobytes() for a in (*samples, *columns))
        return memo.digest(*arrays, repr((described, onsets.owners)), *files)

    def _target(self, renderer: Renderer) -> Path:
        return self.folder / f"{self.name}{renderer.suffix}"

    def _write_set(self, compilation, renderers, options, published, timer) -> list[Path]:
        """Render ``renderers``' files concurrently and publish the changed ones; returns those."""
        stream = compilation.stream

        def job(renderer: Renderer):
            def write(tmp: Path) -> None:
                began = time.perf_counter()
                renderer.write(stream, str(tmp), options)
                timer.renderers[renderer.name] = time.perf_counter() - began

            return self._target(renderer), write

        # The slowest last time starts first: the set is in place when its slowest file is.
        ranked = sorted(renderers, key=lambda r: -self.costs.get(r.name, 0.0))
        rewritten, same = parallel.write_set(self.pool, self.folder, [job(r) for r in ranked])
        self.costs.update((r.name, timer.renderers[r.name]) for r in renderers)
        order = {self._target(r): i for i, r in enumerate(renderers)}  # reported in flag order
        rewritten.sort(key=order.__getitem__)
        published.rewritten += rewritten
        published.unchanged += same
        return rewritten

    def _report(
        self, compilation: Compilation | KitCompilation, published: Published, timer: Timer
    ) -> None:
        from .commands.check import safety_lines, summary_line

        print(summary_line(compilation))
        for verdict in safety_lines(compilation):
            print(f"safety: {verdict}")
        for path in published.rewritten:
            print(f"wrote {path}")
        split = timer.split()
        total = sum(split.values())
        stages = ", ".join(f"{stage} {1000 * s:.0f} ms" for stage, s in split.items())
        kept = len(published.unchanged)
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
                    "cpu": timer.cpu,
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
        session.pool.shutdown(cancel_futures=True)


def _loop(session: Session, watchfiles, limit: int | None) -> int:
    before = session.snapshot()
    ok = session.rebuild()
    rebuilds = 0
    stream = changes(session, watchfiles)
    while limit is None or rebuilds < limit:
        gc_release()  # the last compile's garbage, while no build waits on it
        if not session.changed_since(before):  # else a save landed during the last build
            _say_changed(next(stream))
        before = session.snapshot()
        ok = session.rebuild()
        rebuilds += 1
    return 0 if ok else 2


def _say_changed(paths: set[str]) -> None:
    names = sorted({Path(p).name for p in paths})
    print(f"drumc: {', '.join(names)} changed, rebuilding", file=sys.stderr, flush=True)
