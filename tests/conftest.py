"""Shared test helpers.

Third-party data (the Panda description, MotionBenchMaker problems) lives outside the
package, in the shared data folder; tests find it only through `shared_data()` and skip
with a clear reason when it is absent. The package itself never reads it.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCENES = REPO / "scenes"


@pytest.fixture(scope="session", autouse=True)
def _mesh_cache(tmp_path_factory):
    """Mesh conversions go to a fresh folder (never the user's cache). Decomposition, on by default,
    is off here unless a test turns it on (tests/test_meshes.py, the UR5 wrist test of
    tests/test_third_party_robots.py): the third-party robots' meshes would take minutes each session."""
    saved = {k: os.environ.get(k) for k in ("SCOPT_CACHE_DIR", "SCOPT_MESH_DECOMPOSITION")}
    os.environ["SCOPT_CACHE_DIR"] = str(tmp_path_factory.mktemp("scopt_cache"))
    os.environ["SCOPT_MESH_DECOMPOSITION"] = "off"
    yield
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


def shared_data_dir() -> Path | None:
    """The shared data folder: $SCOPT_SHARED_DATA, else <repo>/../shared/data; None if absent."""
    env = os.environ.get("SCOPT_SHARED_DATA")
    candidate = Path(env).expanduser() if env else REPO.parent / "shared" / "data"
    return candidate if candidate.is_dir() else None


def shared_data(*parts: str) -> Path:
    """A path inside the shared data folder; skips the calling test when it is absent."""
    root = shared_data_dir()
    if root is None:
        where = os.environ.get("SCOPT_SHARED_DATA") or str(REPO.parent / "shared" / "data")
        pytest.skip(f"shared test data not found at {where} (set SCOPT_SHARED_DATA to the data folder)")
    path = root.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared test data {path} not found")
    return path


@pytest.fixture
def shared_data_path():
    """Fixture form of `shared_data()`: the shared data folder (skips when absent)."""
    return shared_data()
