"""Running a sweep: points in batched tasks on joblib, staged output, a results table.

Every point is simulated through ``drumc.library.simulate`` (the content-hashed
stroke cache), so a rerun reads its physics back instead of integrating it;
each point's results row carries a content hash (``key``: the stroke's cache
key and the render options), and a rerun into the same folder keeps a point's
files when its key is unchanged, so it renders nothing and rewrites the same
bytes.  Files are written into a staging folder inside DIR and moved into
place only when every task has succeeded; a failed or interrupted sweep
removes the staging folder and leaves DIR as it was.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import math
import os
import re
import shutil
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import library
from ..cache import spec_key
from ..outputs import atomic_write, signals_held, temporary_folder
from ..physics.spec import BounceStroke
from ..render.audio import ring_seconds, write_wav
from .grid import Grid, Render
from .parallel import parallel_map

FORMAT = "drumc-sweep 1"  # part of every point's key: bump when a point's files change
STATS = (
    "impact_count",
    "duration_s",
    "first_speed",
    "last_speed",
    "interval_mean_s",
    "interval_std_s",
    "interval_min_s",
    "interval_max_s",
)
TASK_SECONDS = 0.1  # estimated work per task: enough that scheduling costs little
BALANCE = 4  # at least this many tasks per job when the sweep is large enough
_POINT_FILE = re.compile(r"point-\d+\.(angles\.txt|wav)\Z")


@dataclass(frozen=True)
class Point:
    index: int
    values: dict
    spec: BounceStroke
    key: str
    reuse: bool  # its files from an earlier run with the same key are kept


@dataclass(frozen=True)
class Summary:
    points: int
    rendered: int
    reused: int
    seconds: float
    files: int


def point_key(spec: BounceStroke, render: Render) -> str:
    """Content hash of one point's outputs: the stroke's cache key and the render options."""
    text = f"{FORMAT}\n{spec_key(spec)}\n{render.stream} {render.audio} {render.rate} {render.seed}"
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def file_names(index: int, width: int, render: Render) -> list[str]:
    stem = f"point-{index:0{width}d}"
    return [f"{stem}.angles.txt"] * render.stream + [f"{stem}.wav"] * render.audio


def impact_stats(times: np.ndarray, speeds: np.ndarray) -> dict:
    """The results-table columns of one stroke (nan where a value does not exist)."""
    d = np.diff(times)
    nan = math.nan
    return {
        "impact_count": len(times),
        "duration_s": float(times[-1]) if len(times) else nan,
        "first_speed": float(speeds[0]) if len(speeds) else nan,
        "last_speed": float(speeds[-1]) if len(speeds) else nan,
        "interval_mean_s": float(d.mean()) if d.size else nan,
        "interval_std_s": float(d.std()) if d.size else nan,
        "interval_min_s": float(d.min()) if d.size else nan,
        "interval_max_s": float(d.max()) if d.size else nan,
    }


def run_task(points: list[Point], stage: str, render: Render, width: int) -> list[dict]:
    """Simulate (through the cache) and render a batch of points; their results rows."""
    rows = []
    for point in points:
        result = library.simulate(point.spec)
        if not point.reuse:
            _render(result, Path(stage), file_names(point.index, width, render), render)
        rows.append(impact_stats(result.impact_times, result.impact_speeds))
    return rows


def _render(result, stage: Path, names: list[str], render: Render) -> None:
    for name in names:
        if name.endswith(".angles.txt"):
            text = "\n".join(repr(v) for v in result.angles.tolist()) + "\n"
            (stage / name).write_text(text, encoding="utf-8")
        else:
            times = result.impact_times
            end = float(times[-1]) + ring_seconds(True) if len(times) else 0.0
            write_wav(
                stage / name,
                times,
                result.impact_speeds,
                max(result.duration, end),
                sample_rate=render.rate,
                seed=render.seed,
            )


def plan(grid: Grid, out: Path) -> list[Point]:
    """Every point with its spec and key; those already in ``out`` with that key are reused."""
    earlier = _earlier_keys(out / "results.csv")
    width = max(5, len(str(grid.size() - 1)))
    points = []
    for i, values in enumerate(grid.points()):
        spec = grid.spec(values)
        key = point_key(spec, grid.render)
        names = file_names(i, width, grid.render)
        reuse = earlier.get(i) == key and all((out / n).is_file() for n in names)
        points.append(Point(i, values, spec, key, reuse))
    return points


def _earlier_keys(path: Path) -> dict[int, str]:
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            return {int(r["point"]): r["key"] for r in csv.DictReader(handle)}
    except (OSError, KeyError, ValueError, TypeError):
        return {}


def chunks(points: list[Point], render: Render, jobs: int) -> list[list[Point]]:
    """Batches of about TASK_SECONDS of estimated work, BALANCE or more per job if possible."""
    if not points:
        return []
    spec = points[0].spec
    seconds = spec.length_samples / spec.rate
    estimate = 0.006 * seconds + render.audio * 0.012 * seconds + render.stream * 0.002
    size = math.ceil(TASK_SECONDS / max(estimate, 1e-4))
    size = max(1, min(size, math.ceil(len(points) / (BALANCE * max(jobs, 1)))))
    return [points[i : i + size] for i in range(0, len(points), size)]


def run_sweep(
    grid: Grid,
    out: Path,
    jobs: int = 1,
    backend: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    scheduler: str | None = None,
) -> Summary:
    """Run every point of ``grid`` into folder ``out``: files and ``results.csv``."""
    start = time.perf_counter()
    points = plan(grid, out)
    width = max(5, len(str(grid.size() - 1)))
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    stage = None
    try:
        with signals_held():  # created and noted at once: an interruption removes it
            stage = temporary_folder(out, out / "sweep")
        mapper = _mapper(grid.render, width, stage, jobs, backend, scheduler)
        rows = _execute(points, grid.render, jobs, mapper, progress)
        table = results_table(grid, points, rows)
        files = _publish(stage, out, points, width, grid.render, table)
    except BaseException:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        if created:
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    reused = sum(p.reuse for p in points)
    return Summary(len(points), len(points) - reused, reused, time.perf_counter() - start, files)


def _execute(points, render, jobs, mapper, progress) -> list[dict]:
    tasks = chunks(points, render, jobs)
    done, rows = 0, []
    for batch, result in zip(tasks, mapper(tasks), strict=True):
        rows.extend(result)
        done += len(batch)
        if progress is not None:
            progress(done, len(points))
    return rows


def _mapper(render, width, stage, jobs, backend, scheduler):
    """tasks -> an iterator of their results rows, in order: in this process, or parallel."""

    def here(tasks) -> Iterable[list[dict]]:
        return (run_task(t, str(stage), render, width) for t in tasks)

    def parallel(tasks) -> Iterable[list[dict]]:
        arguments = [(t, str(stage), render, width) for t in tasks]
        return parallel_map(run_task, arguments, jobs, backend, scheduler)

    return here if jobs == 1 and backend is None else parallel


def results_table(grid: Grid, points: list[Point], rows: list[dict]) -> str:
    """results.csv: point, the grid's parameters, the impact statistics, the point's key."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["point", *grid.names, *STATS, "key"])
    for point, row in zip(points, rows, strict=True):
        values = [_cell(point.values[n]) for n in grid.names]
        writer.writerow([point.index, *values, *(_cell(row[s]) for s in STATS), point.key])
    return buffer.getvalue()


def _cell(value) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value).lower() if isinstance(value, bool) else str(value)


def _publish(stage: Path, out: Path, points, width, render, table: str) -> int:
    """Move the staged files into ``out``, drop point files of an earlier, other sweep,
    write results.csv last."""
    keep = set()
    for point in points:
        keep.update(file_names(point.index, width, render))
    for name in os.listdir(stage):
        if _POINT_FILE.match(name):
            os.replace(stage / name, out / name)
    for name in os.listdir(out):
        if _POINT_FILE.match(name) and name not in keep:
            with contextlib.suppress(OSError):
                os.unlink(out / name)
    with atomic_write(out / "results.csv", "w", encoding="utf-8", newline="") as handle:
        handle.write(table)
    shutil.rmtree(stage, ignore_errors=True)
    return len(keep)


def terminal_progress(stream=sys.stderr) -> Callable[[int, int], None] | None:
    """A one-line progress display on ``stream`` if it is a terminal, else None."""
    if not stream.isatty():
        return None
    start = time.perf_counter()

    def show(done: int, total: int) -> None:
        elapsed = time.perf_counter() - start
        left = elapsed / done * (total - done) if done else 0.0
        stream.write(
            f"\rdrumc: sweep {done}/{total} points ({100 * done / total:3.0f} %), "
            f"{elapsed:6.1f} s, ~{left:6.1f} s left"
        )
        if done >= total:
            stream.write("\n")
        stream.flush()

    return show
