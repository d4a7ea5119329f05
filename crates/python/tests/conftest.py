"""Shared fixtures: the repository, the `kappa` binary the numbers are compared with, and the
paper's results directory."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def kappa_bin():
    """The command line (`KAPPA_BIN`, else the workspace's release build)."""
    path = Path(os.environ.get("KAPPA_BIN", ROOT / "target" / "release" / "kappa"))
    if not path.is_file():
        pytest.fail(f"{path}: no kappa binary to compare with; build it with `cargo build --release` or set KAPPA_BIN")
    return path


@pytest.fixture(scope="session")
def cli(kappa_bin):
    """Runs `kappa ARGS...`; returns the completed process (stdout, stderr as text)."""

    def run(*args):
        return subprocess.run([str(kappa_bin), *map(str, args)], capture_output=True, text=True, cwd=ROOT)

    return run


def cli_message(stderr):
    """The command line's error as one line: its `error:` and `caused by:` lines joined by `: `,
    as the Python exceptions carry it."""
    parts = []
    for line in stderr.splitlines():
        line = line.strip()
        for prefix in ("error: ", "caused by: "):
            if line.startswith(prefix):
                parts.append(line[len(prefix) :])
    return ": ".join(parts)


@pytest.fixture(scope="session")
def paper():
    """`results/paper`: ten configurations of 10,000 disks at eight frequencies."""
    path = ROOT / "results" / "paper"
    if not (path / "kappa-store.json").is_file():
        pytest.fail(f"{path}: the paper's results directory is missing from the checkout")
    return path


@pytest.fixture(scope="session")
def smoke_store(cli, tmp_path_factory):
    """A store written by this kappa: `kappa run workflows/smoke.toml` (two packings, four
    tasks, the summary; well under a minute)."""
    out = tmp_path_factory.mktemp("smoke") / "results"
    r = cli("run", ROOT / "workflows" / "smoke.toml", "--results", out, "--jobs", "2")
    assert r.returncode == 0, r.stderr
    return out


def require(module):
    """``module`` imported, or the test skipped (failed in CI, with KAPPA_REQUIRE_TOOLS=1)."""
    try:
        return __import__(module)
    except ImportError:
        if os.environ.get("KAPPA_REQUIRE_TOOLS") == "1":
            pytest.fail(f"python package `{module}` missing (.ci/run installs it)")
        pytest.skip(f"python package `{module}` not installed")
