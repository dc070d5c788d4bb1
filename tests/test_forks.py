"""Parallel jobs in forked children (drumc.forks) and the two stages that use them:
the cold simulation of library strokes and the rendering of a short piece's outputs."""

from __future__ import annotations

import os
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
