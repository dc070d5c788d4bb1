"""The compile cache (drumc.compiled): a build after a check reuses its compile, and
nothing else is ever reused: another program, other code, a damaged or foreign entry."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_run import drumc
from kit_scores import groove

from drumc import compiled
from drumc.compiler import compile_loaded, compile_program_full
from drumc.ensemble import compile_kit
from drumc.frontend import program_from_text
from drumc.stream import MotorStream

SCORE = """\
tempo 120
meter 4/4
i 1:1 single
i 1:3 single
i 2:1 single
"""


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    folder = tmp_path / "cache"
    monkeypatch.setenv("DRUMC_CACHE_DIR", str(folder))
    return folder / "compile"


class Counted:
    """A compile function that counts its calls."""

    def __init__(self, stages):
        self.stages, self.calls = stages, 0

    def __call__(self, program):
        self.calls += 1
        return self.stages(program)


def same_stream(a: MotorStream, b: MotorStream) -> None:
    assert a.length == b.length and a.rate == b.rate and a.head == b.head
    np.testing.assert_array_equal(a.angles, b.angles)
    np.testing.assert_array_equal(a.onsets.times, b.onsets.times)
    np.testing.assert_array_equal(a.onsets.speeds, b.onsets.speeds)


def test_the_same_program_compiles_once(cache):
    stages = Counted(compile_program_full)
    first = compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
    again = compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
    assert stages.calls == 1
    assert again is not first  # read back from the entry, not a copy in memory
    same_stream(first.stream, again.stream)
    assert len(list(cache.glob("*.pickle"))) == 1


def test_a_kit_compile_comes_back_whole(cache):
    stages = Counted(compile_kit)
    first = compiled.compile_cached(program_from_text(groove(), "k.drum"), stages)
    again = compiled.compile_cached(program_from_text(groove(), "k.drum"), stages)
    assert stages.calls == 1
    assert list(again.arms) == list(first.arms) == ["R", "L", "K"]
    for arm in first.arms:
        same_stream(first.arms[arm].stream, again.arms[arm].stream)
        assert again.arms[arm].verdict.ok
    same_stream(first.stream, again.stream)


@pytest.mark.parametrize(
    "edit",
    [
        lambda s: s.replace("i 2:1 single", "i 2:2 single"),  # a note moved
        lambda s: s.replace("tempo 120", "tempo 121"),
        lambda s: s + "i 3:1 single\n",
    ],
)
def test_another_program_is_compiled_again(cache, edit):
    stages = Counted(compile_program_full)
    compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
    other = compiled.compile_cached(program_from_text(edit(SCORE), "s.drum"), stages)
    assert stages.calls == 2
    fresh = compile_program_full(program_from_text(edit(SCORE), "s.drum"))
    same_stream(other.stream, fresh.stream)


def test_other_code_never_trusts_an_entry(cache, monkeypatch):
    stages = Counted(compile_program_full)
    compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
    monkeypatch.setattr(compiled, "code_fingerprint", lambda: "an edited compiler")
    compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
    assert stages.calls == 2


def test_a_damaged_entry_is_a_miss_and_is_replaced(cache):
    stages = Counted(compile_program_full)
    compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
    (entry,) = cache.glob("*.pickle")
    blob = bytearray(entry.read_bytes())
    blob[-10] ^= 0xFF  # one flipped byte in the pickle: its digest no longer matches
    entry.write_bytes(bytes(blob))
    again = compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
    assert stages.calls == 2
    same_stream(again.stream, compile_program_full(program_from_text(SCORE, "s.drum")).stream)
    assert compiled.load(entry.stem) is not None  # stored again, whole


def test_a_forged_entry_with_a_matching_digest_still_needs_the_owner(cache):
    """An entry is code (a pickle): one in a folder others can write to is never read."""
    stages = Counted(compile_program_full)
    compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
    os.chmod(cache, 0o777)
    try:
        compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
        assert stages.calls == 2
    finally:
        os.chmod(cache, 0o700)
    (entry,) = cache.glob("*.pickle")
    os.chmod(entry, 0o666)
    compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
    assert stages.calls == 3


def test_a_long_score_is_not_stored(cache, monkeypatch):
    monkeypatch.setattr(compiled, "MAX_NOTES", 2)
    stages = Counted(compile_program_full)
    for _ in range(2):
        compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
    assert stages.calls == 2 and not cache.exists()


def test_a_compile_quicker_than_its_pickle_is_not_stored(cache):
    """Reading an entry back takes about as long as pickling it: a compile that took
    less than twice that is done again rather than kept."""
    program = program_from_text(SCORE, "s.drum")
    done = compile_program_full(program)
    instant = Counted(lambda _program: done)  # the compile, already made: no time at all
    for _ in range(2):
        compiled.compile_cached(program, instant)
    assert instant.calls == 2 and not list(cache.glob("*.pickle"))


def test_a_long_stream_is_not_stored(cache, monkeypatch):
    monkeypatch.setattr(compiled, "MAX_SAMPLES", 100)
    stages = Counted(compile_program_full)
    for _ in range(2):
        compiled.compile_cached(program_from_text(SCORE, "s.drum"), stages)
    assert stages.calls == 2


def test_the_least_recently_used_entries_go_first(cache, monkeypatch):
    monkeypatch.setattr(compiled, "MAX_ENTRIES", 2)
    keys = []
    for i, tempo in enumerate((100, 110, 120)):
        program = program_from_text(SCORE.replace("tempo 120", f"tempo {tempo}"), "s.drum")
        compiled.compile_cached(program, compile_program_full)
        keys.append(compiled.key_of(program))
        os.utime(cache / f"{keys[-1]}.pickle", (1e6 + i, 1e6 + i))  # used a second apart
    assert {p.stem for p in cache.glob("*.pickle")} == set(keys[1:])


def test_the_stream_pickles_whole():
    stream = compile_program_full(program_from_text(SCORE, "s.drum")).stream
    back = pickle.loads(pickle.dumps(stream))
    same_stream(stream, back)
    assert back.name == stream.name and back.controller == stream.controller
    with pytest.raises(AttributeError, match="immutable"):
        back.name = "x"


def test_compile_loaded_caches_only_when_asked(cache):
    program = program_from_text(SCORE, "s.drum")
    compile_loaded(program)
    assert not cache.exists()
    compile_loaded(program, cached=True)
    assert len(list(cache.glob("*.pickle"))) == 1


def test_a_build_after_a_check_writes_what_a_cold_build_writes(tmp_path):
    """The end-to-end truth: the same files, byte for byte, from a reused compile."""
    score = tmp_path / "kit.drum"
    score.write_text(groove(), encoding="utf-8")
    cold_env = {**os.environ, "DRUMC_CACHE_DIR": str(tmp_path / "cold")}
    warm_env = {**os.environ, "DRUMC_CACHE_DIR": str(tmp_path / "warm")}
    skip = ["--no-plot", "--no-notation", "--no-rosbag"]
    assert drumc("check", score, env=warm_env).returncode == 0
    assert list((tmp_path / "warm" / "compile").glob("*.pickle"))
    built = drumc("build", score, "-o", tmp_path / "warm-out", *skip, env=warm_env)
    cold = drumc("build", score, "-o", tmp_path / "cold-out", *skip, env=cold_env)
    assert built.returncode == cold.returncode == 0, built.stderr + cold.stderr
    files = sorted(p.name for p in (tmp_path / "cold-out").iterdir())
    assert files == sorted(p.name for p in (tmp_path / "warm-out").iterdir())
    for name in files:
        warm = (tmp_path / "warm-out" / name).read_bytes()
        assert warm == (tmp_path / "cold-out" / name).read_bytes(), name


def test_a_kit_program_pickles_the_same_whatever_the_string_hashing(tmp_path):
    """The compile cache's key is the program's pickle: it must not depend on the hash
    seed of the process (a kit's drums were once kept in a set's order), and neither
    may any file a build writes."""
    score = tmp_path / "kit.drum"
    score.write_text(groove(), encoding="utf-8")
    probe = (
        "import hashlib, pickle, sys; from drumc.frontend import load_program; "
        "print(hashlib.sha256(pickle.dumps(load_program(sys.argv[1]), 5)).hexdigest())"
    )
    keys, outputs = set(), []
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed, "DRUMC_CACHE_DIR": str(tmp_path / seed)}
        run = subprocess.run(
            [sys.executable, "-c", probe, str(score)], env=env, capture_output=True, text=True
        )
        assert run.returncode == 0, run.stderr
        keys.add(run.stdout.strip())
        out = tmp_path / f"out{seed}"
        built = drumc("build", score, "-o", out, "--no-plot", "--no-notation", env=env)
        assert built.returncode == 0, built.stderr
        outputs.append({p.name: p.read_bytes() for p in out.iterdir()})
    assert len(keys) == 1
    assert outputs[0] == outputs[1]


def test_an_orchestra_put_next_to_the_score_is_found_after_a_reuse(tmp_path):
    """The score is resolved every time: a copy of the shipped orchestra, edited and put
    beside the score, is what the next check plays (the stored compile is not reused)."""
    env = {**os.environ, "DRUMC_CACHE_DIR": str(tmp_path / "cache")}
    score = tmp_path / "s.drum"
    score.write_text(SCORE, encoding="utf-8")
    first = drumc("check", score, env=env)
    assert first.returncode == 0, first.stderr
    shipped = Path(__file__).resolve().parent.parent / "orchestra" / "rdp.orc"
    edited = shipped.read_text(encoding="utf-8").replace(
        "max_angle=1.2rad max_speed=60rad/s", "max_angle=1.2rad max_speed=55rad/s"
    )
    assert edited != shipped.read_text(encoding="utf-8")
    (tmp_path / "rdp.orc").write_text(edited, encoding="utf-8")
    again = drumc("check", score, env=env)
    assert again.returncode == 0, again.stderr
    assert "of 60 rad/s" in first.stdout and "of 55 rad/s" in again.stdout
