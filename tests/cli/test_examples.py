"""Every example runs with --quick (their headers promise the command that runs them)."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).parents[2] / "examples").glob("[0-9][0-9]_*.py"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_quick(path, tmp_path):
    assert f"python examples/{path.name}" in path.read_text(), "the header must end with the command that runs it"
    p = subprocess.run([sys.executable, str(path), "--quick", "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "settled at" in p.stdout and (tmp_path / "sheet.png").exists()
