"""Every script in examples/ runs as a user runs it (its own process, from another folder, its
outputs in a temporary folder) and prints what it promises."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted(p for p in (ROOT / "examples").glob("*.py") if not p.name.startswith("_"))
# what each example's output must hold (a line it prints only when its work succeeded)
EXPECTED = {
    "one_jump.py": ["status: verified", "plan written to"],
    "two_rope_wall_map.py": ["wall targets reachable at mu = 0.8", "map written to"],
    "rock_wall_from_file.py": ["wall: HeightMap from my-wall.npz", "reachable"],
    "study.py": ["fu_max_N", "200.0", "1000.0"],
    "load_results.py": ["pandas: 56 rows, mu is float64", "reachable_area_m2"],
}


def test_every_example_has_its_expectations():
    assert sorted(p.name for p in EXAMPLES) == sorted(EXPECTED)


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_the_example_runs(script, tmp_path):
    p = subprocess.run([sys.executable, str(script), str(tmp_path / "out")], cwd=tmp_path,
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    for text in EXPECTED[script.name]:
        assert text in p.stdout, (text, p.stdout)
    assert any((tmp_path / "out").rglob("*")), "the example wrote nothing into its output folder"
