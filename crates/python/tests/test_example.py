"""The example script runs on results/paper and writes its figure."""

import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "kappa_omega.py"


def test_example_plots_kappa_of_omega_from_the_paper_results(paper, tmp_path):
    r = subprocess.run([sys.executable, str(EXAMPLE), str(paper), "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "80 tasks, 80 done" in r.stdout
    # The refit of seed 0 at omega 1.9 is the stored fit.
    line = next(l for l in r.stdout.splitlines() if l.startswith("task "))
    assert "kappa = 0.6989" in line and line.endswith("stored kappa = 0.6989")
    png = tmp_path / "kappa_omega.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
