"""Every benchmark still starts: its imports resolve and it describes its options (they
are run by hand, so nothing else notices a broken one)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = sorted((Path(__file__).resolve().parents[1] / "benchmarks").glob("bench_*.py"))


def test_the_benchmarks_are_found():
    assert len(BENCHMARKS) >= 10


@pytest.mark.parametrize("path", BENCHMARKS, ids=lambda p: p.stem)
def test_a_benchmark_starts_and_describes_its_options(path: Path):
    got = subprocess.run([sys.executable, str(path), "--help"], capture_output=True, text=True,
                         timeout=120)
    assert got.returncode == 0, got.stderr
    assert got.stdout.startswith(f"usage: {path.name}") and got.stderr == ""
