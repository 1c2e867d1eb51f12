"""Every benchmark script the benchmark pages (docs/benchmarks/*.md, indexed by
docs/BENCHMARKS.md) tell a reader to run exists and starts: its imports and its command line
parse (``--help``), so a change elsewhere cannot break one unnoticed."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

import procs

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "benchmarks").glob("*/*.py"))
PAGES = sorted((ROOT / "docs" / "benchmarks").glob("*.md"))


def test_the_benchmarks_are_found():
    assert len(SCRIPTS) >= 20
    assert len(PAGES) >= 6


def test_every_script_the_pages_name_exists():
    named = {m for page in PAGES for m in re.findall(r"benchmarks/[a-z_]+/[A-Za-z0-9_]+\.(?:py|sh)", page.read_text())}
    assert len(named) >= 20
    missing = sorted(name for name in named if not (ROOT / name).is_file())
    assert not missing, f"named in docs/benchmarks/ but absent: {missing}"


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_a_benchmark_script_starts(script):
    proc = procs.run([sys.executable, script, "--help"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "usage:" in proc.stdout
