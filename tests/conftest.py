import os

import pytest
from hypothesis import settings


def pytest_addoption(parser):
    parser.addoption(
        "--update-golden",
        action="store_true",
        default=False,
        help="rewrite the golden files under tests/golden/ from the current output",
    )


@pytest.fixture
def update_golden(request):
    return request.config.getoption("--update-golden")


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    # Each test session uses a private stroke cache, never the user's.
    cache = tmp_path_factory.getbasetemp() / "stroke-cache"
    monkeypatch.setenv("DRUMC_CACHE_DIR", str(cache))


# CI runs the property tests on a fixed sequence of examples, so a submission
# cannot pass or fail by the luck of the draw; local runs keep exploring.
settings.register_profile("ci", derandomize=True, deadline=None)
if os.environ.get("CI"):
    settings.load_profile("ci")
