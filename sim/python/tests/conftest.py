"""Shared fixtures. The system test `tests/tests/system/python.rs` (run by `cargo test
--workspace --release`) runs this suite in its own virtual environment with the
workspace's build of the extension installed, and passes the paths below."""

from __future__ import annotations

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


def _path(variable: str, default: pathlib.Path) -> pathlib.Path:
    return pathlib.Path(os.environ.get(variable, default))


@pytest.fixture(scope="session")
def learner_binary() -> pathlib.Path:
    """`target/release/learner` (PRIORNAV_LEARNER overrides)."""
    path = _path("PRIORNAV_LEARNER", REPO / "target" / "release" / "learner")
    if not path.exists():
        pytest.skip(f"{path} is not built (cargo build --release)")
    return path


@pytest.fixture(scope="session")
def rust_episodes() -> pathlib.Path:
    """Episodes stepped by sim::env::Env itself, written by the system test
    (PRIORNAV_RUST_EPISODES)."""
    value = os.environ.get("PRIORNAV_RUST_EPISODES")
    if not value:
        pytest.skip("PRIORNAV_RUST_EPISODES is not set (the system test writes it)")
    return pathlib.Path(value)
