"""Parallel jobs in forked children (drumc.forks) and the two stages that use them:
the cold simulation of library strokes and the rendering of a short piece's outputs."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

import numpy as np
import pytest

from drumc import forks, frontend, library
from drumc.cache import load
from drumc.compiler import compile_file_full
from drumc.errors import DrumcError, SourceError, Span
from drumc.physics import engine
from drumc.render import load_all, publish

ROOT = Path(__file__).resolve().parent.parent
needs_fork = pytest.mark.skipif(forks.cores() < 2, reason="needs fork and two cores")


@needs_fork
def test_jobs_run_in_children_and_return_in_job_order():
    results = forks.run([lambda i=i: (i * i, os.getpid()) for i in range(7)])
    assert [value for value, _ in results] == [i * i for i in range(7)]
    assert os.getpid() not in {pid for _, pid in results}


def test_one_worker_runs_the_jobs_here_in_order():
    seen: list[int] = []
    assert forks.run([lambda i=i: seen.append(i) or i for i in range(3)], workers=1) == [0, 1, 2]
    assert seen == [0, 1, 2]  # appended in this process: no child


@needs_fork
def test_a_jobs_error_is_raised_in_the_parent_as_it_was():
    span = Span("x.drum", 3, 4, 3, 9)

    def bad():
        raise SourceError("no such stroke", span, hint="did you mean 'single'?")

    with pytest.raises(SourceError) as info:
        forks.run([lambda: 1, bad, lambda: 3])
    assert info.value.message == "no such stroke"
    assert info.value.span == span and info.value.hint == "did you mean 'single'?"


@needs_fork
def test_a_child_that_dies_without_a_result_is_an_error_not_a_hang():
    with pytest.raises(DrumcError, match="died without a result"):
        forks.run([lambda: 1, lambda: os._exit(3)])


def test_batches_are_balanced_by_length_and_keep_every_spec():
    specs = list(frontend.rdp_strokes().values())
    batches = library._batches(specs, 2)
    assert sorted(map(repr, (s for b in batches for s in b))) == sorted(map(repr, specs))
    loads = [sum(s.length_samples for s in b) for b in batches]
    assert max(loads) - min(loads) <= max(s.length_samples for s in specs)


def test_cold_strokes_simulated_in_parallel_equal_the_engine_and_are_cached():
    specs = [frontend.stroke(name) for name in ("single", "gravity_p", "l2h_mf", "h2l_f")]
    results = library.simulate_missing(specs)
    for spec in specs:
        expected = engine.simulate(spec)
        np.testing.assert_array_equal(results[spec].angles, expected.angles)
        np.testing.assert_array_equal(results[spec].impact_times, expected.impact_times)
        assert load(spec) is not None  # stored by the child that simulated it


def _build(folder: Path, monkeypatch, limit: int) -> dict[str, bytes]:
    monkeypatch.setattr(publish, "PARALLEL_MAX_SAMPLES", limit)
    compilation = compile_file_full(ROOT / "scores" / "examples" / "tour.drum")
    renderers = [r for r in load_all().values() if r.name != "rosbag"]
    publish.write_all(
        compilation.stream, renderers, folder, "tour", {"seed": 0, "program": compilation.program}
    )
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_outputs_rendered_side_by_side_are_the_files_rendered_in_turn(tmp_path, monkeypatch):
    parallel = _build(tmp_path / "parallel", monkeypatch, 10**9)
    in_turn = _build(tmp_path / "in_turn", monkeypatch, 0)
    assert parallel.keys() == in_turn.keys() and len(parallel) >= 8
    for name in parallel:
        assert parallel[name] == in_turn[name], name


PREPARED_IN: int | None = None  # the pid of the process that ran _prepare


def _prepare() -> None:
    global PREPARED_IN
    PREPARED_IN = os.getpid()


def _where() -> tuple[int | None, int]:
    return PREPARED_IN, os.getppid()


@needs_fork
def test_a_standby_prepares_at_once_and_runs_the_jobs_in_its_own_workers():
    with forks.standby(f"{__name__}:_prepare"):
        first = forks.run([_where, _where, _where], prepare=_prepare)
        second = forks.run([_where], prepare=_prepare)  # a standby serves every batch
    assert PREPARED_IN is None  # never prepared here
    helpers = {prepared for prepared, _ in first + second}
    assert len(helpers) == 1 and os.getpid() not in helpers
    # Each job ran in a worker of the standby, which inherited what it prepared
    # (a batch of one job runs in the standby itself).
    assert {parent for _, parent in first} == helpers
    with pytest.raises(ChildProcessError):
        os.waitpid(helpers.pop(), os.WNOHANG)  # reaped on the way out


@needs_fork
def test_without_a_standby_run_prepares_here_first(monkeypatch):
    monkeypatch.setattr(f"{__name__}.PREPARED_IN", None)
    assert forks.run([_where, _where], prepare=_prepare)[0][0] == os.getpid()


def _bad() -> None:
    raise SourceError("no such stroke", Span("x.drum", 1, 2, 1, 5))


def _kill_the_standby() -> None:
    assert PREPARED_IN is not None and PREPARED_IN != os.getpid()
    os.kill(PREPARED_IN, 9)


@needs_fork
def test_a_standby_returns_a_jobs_error_and_reports_its_own_death(monkeypatch):
    # Jobs cross to the standby pickled: module-level functions, not lambdas.
    with forks.standby(f"{__name__}:_prepare"):
        with pytest.raises(SourceError, match="no such stroke") as info:
            forks.run([_where, _bad], prepare=_prepare)
        assert info.value.span == Span("x.drum", 1, 2, 1, 5)
        with pytest.raises(DrumcError, match="died without a result"):
            forks.run([_kill_the_standby, _kill_the_standby], prepare=_prepare)
        monkeypatch.setattr(f"{__name__}.PREPARED_IN", None)
        here = forks.run([_where, _where], prepare=_prepare)  # the standby is gone
        assert here[0][0] == os.getpid()


@needs_fork
def test_a_standby_with_nothing_to_do_stops_at_once():
    with forks.standby(f"{__name__}:_prepare"):
        helper = forks._STANDBY[f"{__name__}:_prepare"]
        assert forks.run([], prepare=_prepare) == []
        assert not helper.alive and not Path(helper.folder).exists()


def test_the_standby_starts_only_for_a_compile_with_an_empty_stroke_cache(tmp_path, monkeypatch):
    from drumc import cache, cli

    monkeypatch.setenv("DRUMC_CACHE_DIR", str(tmp_path / "missing"))
    assert cli._simulates_cold(["build", "a.drum", "-o", "out"])
    assert cli._simulates_cold(["check", "a.drum"])
    assert not cli._simulates_cold(["--version"]) and not cli._simulates_cold(["plot", "a"])
    assert not cli._simulates_cold(["build", "--help"])
    monkeypatch.setenv("DRUMC_CACHE_DIR", str(tmp_path))
    (tmp_path / "notes.txt").write_text("not a stroke")
    assert cli._simulates_cold(["check", "a.drum"])
    (tmp_path / "0123.npz").write_bytes(b"")
    assert not cli._simulates_cold(["check", "a.drum"])
    for value in (str(tmp_path), ""):  # the folder drumc.cache reads, set or not
        monkeypatch.setenv("DRUMC_CACHE_DIR", value)
        assert Path(cli._cache_folder()) == cache.cache_dir()


def test_a_cold_build_through_the_standby_writes_the_warm_builds_files(tmp_path):
    from cli_run import drumc

    score = ROOT / "scores" / "examples" / "tour.drum"
    files = {}
    for run, cache in (("cold", tmp_path / "cache"), ("warm", tmp_path / "cache")):
        out = tmp_path / run
        env = dict(os.environ, DRUMC_CACHE_DIR=str(cache))
        done = drumc("build", score, "-o", out, "--no-rosbag", "--no-notation", env=env)
        assert done.returncode == 0, done.stderr
        files[run] = {p.name: p.read_bytes() for p in sorted(out.iterdir())}
    assert list((tmp_path / "cache").glob("*.npz"))  # the standby's workers stored them
    assert files["cold"].keys() == files["warm"].keys() and len(files["cold"]) >= 8
    for name in files["cold"]:
        assert files["cold"][name] == files["warm"][name], name


def test_a_short_pieces_outputs_start_longest_first(tmp_path, monkeypatch):
    started: list[str] = []

    def in_order(jobs, workers=None, prepare=None):
        # The outputs' jobs each render one Renderer (the strokes' jobs come first).
        started.extend(job.args[0].name for job in jobs if job.func is publish._render)
        return [job() for job in jobs]

    monkeypatch.setattr(forks, "run", in_order)
    compilation = compile_file_full(ROOT / "scores" / "examples" / "tour.drum")
    renderers = [r for r in load_all().values() if r.name not in ("notation", "plot")]
    publish.write_all(compilation.stream, renderers, tmp_path, "tour", {"seed": 0})
    ranked = [name for name in publish.LONGEST_FIRST if name in started]
    assert started[: len(ranked)] == ranked == ["trajectory", "csv", "audio", "rosbag"]
    others = [r.name for r in renderers if r.name not in ranked and not r.last]
    assert started[len(ranked) :] == others  # the short ones in registry order


def test_a_long_stream_trims_the_heap_after_each_output_in_turn(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(publish, "trim_heap", lambda: calls.append(1) or True)
    files = _build(tmp_path / "in_turn", monkeypatch, 0)
    assert len(calls) == len([f for f in files if not f.endswith(".manifest.json")])


@pytest.mark.skipif(
    not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc",
    reason="malloc_trim is glibc's",
)
def test_the_heap_is_trimmed_through_glibc():
    from drumc.sources import trim_heap

    assert trim_heap() is True
