"""Fixtures shared by the replay / session / report tests: one short offline bilateral run with
contacts (replay_data.run_offline), the session bag written from it, and that bag loaded.

Session-scoped: the run and the bag are made once per pytest process and only read by the tests
(a test that moves a file of the bag puts it back in a ``finally``)."""

from __future__ import annotations

import pytest

from eaob_teleop.replay.session import load_session

from replay_data import CONTACT, run_offline, write_session


@pytest.fixture(scope="session")
def offline():
    """(cfg, result, kept estimates) of thesis_5_4_3 for 0.3 s with four contacts."""
    return run_offline(duration_s=0.3, overrides=CONTACT)


@pytest.fixture(scope="session")
def bag(offline, tmp_path_factory):
    cfg, result, kept = offline
    return write_session(tmp_path_factory.mktemp("syn") / "session", cfg, result, kept)


@pytest.fixture(scope="session")
def session(bag):
    return load_session(bag)
