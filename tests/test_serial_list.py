"""The serial list in tests/conftest.py names tests that exist (a renamed test would silently run in parallel)."""
from __future__ import annotations

import subprocess
import sys

from conftest import ROOT, SERIAL


def test_every_serial_entry_names_a_collected_test():
    r = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", "tests"],
                       capture_output=True, text=True, timeout=240, cwd=ROOT)
    ids = [line.strip() for line in r.stdout.splitlines() if "::" in line]
    assert len(ids) > 100, r.stdout[-2000:] + r.stderr[-2000:]
    stale = [s for s in SERIAL if not any(i.startswith(s) for i in ids)]
    assert not stale, f"tests/conftest.py SERIAL entries that name no test: {stale}"
