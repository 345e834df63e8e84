"""``yarnfit fit`` prints the report's warnings, one line each, after its summary."""

from __future__ import annotations

import subprocess
import sys

CODE = "import sys; from core.cli import main; sys.exit(main(sys.argv[1:]))"


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", CODE, *args], capture_output=True, text=True, timeout=300)


def test_cli_fit_warns_of_a_sample_under_half_a_ply_turn(tmp_path):
    # 0.2 cm of cotton1, whose plies turn every 0.45 cm
    fibers, out = tmp_path / "cotton1.txt", tmp_path / "p.json"
    made = _cli("generate", "cotton1", "--length", "0.2", "-o", str(fibers), "-q")
    assert made.returncode == 0, made.stderr
    fit = _cli("fit", str(fibers), "-o", str(out), "--no-progress")
    assert fit.returncode == 0, fit.stderr
    lines = fit.stderr.splitlines()
    assert lines[0].startswith("fitted ")
    assert any(line.startswith("yarnfit fit: warning: the sample spans") and "of a ply turn" in line
               for line in lines[1:]), fit.stderr
