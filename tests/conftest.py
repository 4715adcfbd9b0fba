"""Shared test set-up: a per-session scenario cache, so tests never touch the user's cache."""

import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _scenario_cache(tmp_path_factory):
    # xdist workers each get their own folder; the generator's atomic rename makes sharing safe
    # anyway, but a private cache keeps test runs independent of earlier ones.
    os.environ["LANECHANGE_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield
