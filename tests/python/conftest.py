"""Shared fixtures of the Python suite: every available backend, fresh seeded random inputs
(DAA_TEST_SEED replays one; a failing test's report names its seed and backend), and the
data folder. Run: python -m pytest tests/python (PYTHONPATH=build/python for a build tree;
ctest runs it so)."""

import os
import random

import numpy as np
import pytest

import daa

DATA_DIR = os.environ.get("DAA_DATA_DIR", os.path.join(os.path.dirname(__file__), "..", "..", "data"))


def available_backends():
    return [b["name"] for b in daa.backends() if b["available"]]


def required_backends():
    return [n for n in os.environ.get("DAA_REQUIRE_BACKENDS", "").split(",") if n]


BACKENDS = available_backends()


@pytest.fixture(params=BACKENDS)
def backend(request):
    """Each available backend by name (the reference included)."""
    request.node.daa_backend = request.param
    return request.param


@pytest.fixture
def ctx(backend):
    return daa.Context(backend)


@pytest.fixture(scope="session")
def ref():
    return daa.Context("reference")


@pytest.fixture
def seed(request):
    s = int(os.environ["DAA_TEST_SEED"]) if "DAA_TEST_SEED" in os.environ else random.SystemRandom().randrange(2**32)
    request.node.daa_seed = s
    return s


@pytest.fixture
def rng(seed):
    return np.random.default_rng(seed)


def random_image(rng, dtype, height, width):
    """Uniform in [0, 1] of full scale, as tests/harness.cpp's random_image."""
    v = rng.random((height, width))
    dtype = np.dtype(dtype)
    if dtype == np.uint8:
        return np.rint(v * 255).astype(np.uint8)
    if dtype == np.uint16:
        return np.rint(v * 65535).astype(np.uint16)
    return v.astype(np.float32)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if rep.failed:
        what = []
        if hasattr(item, "daa_backend"):
            what.append(f"backend={item.daa_backend}")
        if hasattr(item, "daa_seed"):
            what.append(f"seed={item.daa_seed} (replay: DAA_TEST_SEED={item.daa_seed})")
        if what:
            rep.sections.append(("daa", " ".join(what)))
