"""The on-disk stroke cache: round trip, rebuilding bad entries, keys, concurrency."""

import multiprocessing
import os

import numpy as np
import pytest

from drumc import cache, library
from drumc.physics.spec import BounceStroke

SPEC = BounceStroke(theta0=0.3, length_samples=1500)


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("DRUMC_CACHE_DIR", str(tmp_path / "c"))
    return tmp_path / "c"


def _assert_same(a, b):
    for name in ("angles", "impact_times", "impact_speeds", "grip"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.floor == b.floor and a.rate == b.rate and a.info == b.info and a.spec == b.spec


def test_round_trip(cache_dir):
    first = library.simulate(SPEC)
    entry = cache_dir / f"{cache.spec_key(SPEC)}.npz"
    assert entry.is_file()
    loaded = cache.load(SPEC)
    assert loaded is not None
    _assert_same(first, loaded)
    _assert_same(first, library.simulate(SPEC))


def test_location_follows_the_environment(cache_dir, monkeypatch):
    assert cache.cache_dir() == cache_dir
    monkeypatch.delenv("DRUMC_CACHE_DIR")
    assert cache.cache_dir().name.lower() == "drumc"


def test_key_depends_on_every_parameter_and_the_engine_version(monkeypatch):
    key = cache.spec_key(SPEC)
    assert cache.spec_key(BounceStroke(theta0=0.3, length_samples=1500)) == key
    assert cache.spec_key(BounceStroke(theta0=0.3000000001, length_samples=1500)) != key
    monkeypatch.setattr(cache, "ENGINE_VERSION", "test-stale")
    assert cache.spec_key(SPEC) != key


def test_stale_engine_entry_is_not_used(cache_dir, monkeypatch):
    library.simulate(SPEC)
    monkeypatch.setattr(cache, "ENGINE_VERSION", "test-stale")
    assert cache.load(SPEC) is None


def test_garbage_entry_is_rebuilt(cache_dir):
    good = library.simulate(SPEC)
    entry = cache_dir / f"{cache.spec_key(SPEC)}.npz"
    entry.write_bytes(b"not a zip file at all")
    assert cache.load(SPEC) is None
    _assert_same(good, library.simulate(SPEC))
    assert cache.load(SPEC) is not None  # rewritten


def test_tampered_samples_fail_the_checksum(cache_dir):
    good = library.simulate(SPEC)
    entry = cache_dir / f"{cache.spec_key(SPEC)}.npz"
    with np.load(entry) as data:
        stored = {name: data[name] for name in data.files}
    stored["angles"] = stored["angles"] + 1e-9
    np.savez(entry, **stored)
    assert cache.load(SPEC) is None
    _assert_same(good, library.simulate(SPEC))


def test_entry_for_another_spec_is_not_trusted(cache_dir):
    other = BounceStroke(theta0=0.1, length_samples=1500)
    library.simulate(other)
    source = cache_dir / f"{cache.spec_key(other)}.npz"
    os.replace(source, cache_dir / f"{cache.spec_key(SPEC)}.npz")
    assert cache.load(SPEC) is None


def test_unwritable_cache_still_simulates(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder should be")
    monkeypatch.setenv("DRUMC_CACHE_DIR", str(blocker / "sub"))
    assert library.simulate(SPEC).angles.shape == (1500,)


def _simulate_in_child(args):
    directory, theta0 = args
    os.environ["DRUMC_CACHE_DIR"] = directory
    spec = BounceStroke(theta0=theta0, length_samples=1500)
    result = library.simulate(spec)
    return float(result.angles.sum())


def test_concurrent_runs_leave_a_valid_entry(cache_dir):
    context = multiprocessing.get_context("spawn")
    with context.Pool(2) as pool:
        sums = pool.map(_simulate_in_child, [(str(cache_dir), 0.3)] * 6)
    assert len(set(sums)) == 1
    assert [p.suffix for p in cache_dir.iterdir()] == [".npz"]  # no temp files left
    loaded = cache.load(SPEC)
    assert loaded is not None and float(loaded.angles.sum()) == sums[0]


def test_an_edited_engine_does_not_trust_old_entries(monkeypatch):
    spec = BounceStroke(theta0=0.1, length_samples=300)
    before = cache.spec_key(spec)
    monkeypatch.setattr(cache, "engine_fingerprint", lambda: "an edited engine")
    assert cache.spec_key(spec) != before


def test_the_fingerprint_follows_the_engine_source(tmp_path, monkeypatch):
    import shutil

    copy = tmp_path / "physics"
    shutil.copytree(cache._PHYSICS, copy)
    monkeypatch.setattr(cache, "_PHYSICS", copy)
    cache.engine_fingerprint.cache_clear()
    try:
        original = cache.engine_fingerprint()
        with open(copy / "bounce.py", "a", encoding="utf-8") as handle:
            handle.write("\n# an edit\n")
        cache.engine_fingerprint.cache_clear()
        assert cache.engine_fingerprint() != original
    finally:
        cache.engine_fingerprint.cache_clear()
