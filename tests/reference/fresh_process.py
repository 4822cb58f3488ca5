"""Run a snippet in a fresh Python process (what a new `dlcc` command imports and computes)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def fresh_process_lines(code: str) -> list[str]:
    """The lines ``code`` prints in a new interpreter started in the repository (the
    environment, e.g. the cache folder, inherited); raises if it fails."""
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, check=True)
    return done.stdout.splitlines()
