"""Fixtures of the bag tests: the replay binary must have been built (scripts/test-all
builds it first)."""
import pytest

import bagkit


def pytest_collection_modifyitems(config, items):
    if not bagkit.BIN.exists():
        pytest.exit(f"{bagkit.BIN} missing: cargo build --release --bin speed-advisor", 2)


@pytest.fixture(scope="session")
def sim_bag(tmp_path_factory):
    """A simulated two-leg drive (about 5 min recorded, about 5000 messages)."""
    out = tmp_path_factory.mktemp("sim") / "sim"
    bagkit.run("simulate", "--legs", "2", "-o", out)
    return out


@pytest.fixture(scope="session")
def sim_replay(sim_bag, tmp_path_factory):
    """The full replay of the simulated drive, with its summary."""
    out = tmp_path_factory.mktemp("simrep") / "rep"
    summary = out.parent / "summary.json"
    p = bagkit.replay(sim_bag, out, "--summary-json", summary)
    return out, summary, p
