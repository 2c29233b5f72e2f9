"""What every example shares: where it writes (the first argument, default results/examples)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]   # the checkout: configs/ is read from here


def out_dir(name: str) -> Path:
    """The example's output folder: ``<argv[1] or results/examples>/<name>``, created."""
    base = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results") / "examples"
    out = base / name
    out.mkdir(parents=True, exist_ok=True)
    return out
