#!/usr/bin/env python3
"""Set up mrff in ./.venv (idempotent) and run one job in it.

    python3 dev.py reproduce [options]   set up, then run `mrff reproduce`
    python3 dev.py test [pytest options] set up with the test extras, then run the test suite
    python3 dev.py bench [options]       set up, then run the benchmarks
    python3 dev.py setup                 only set up

Needs only Python >= 3.11 with venv and pip. The virtual environment is rebuilt when
pyproject.toml changes (a hash of it is kept in .venv/.mrff-setup).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
STAMP = VENV / ".mrff-setup"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PYTHON = BIN / ("python.exe" if os.name == "nt" else "python")


def _setup() -> None:
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if STAMP.exists() and STAMP.read_text().strip() == digest and PYTHON.exists():
        return
    if sys.version_info < (3, 11):  # noqa: UP036 - dev.py may run on an older python3
        sys.exit(f"dev.py: mrff needs Python >= 3.11, this is {sys.version.split()[0]}")
    if not PYTHON.exists():
        print(f"dev.py: creating {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    print("dev.py: installing mrff with its test and dev extras", flush=True)
    pip = [str(PYTHON), "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "install", "--upgrade", "pip"], check=True)
    subprocess.run([*pip, "install", "-e", f"{ROOT}[test,dev]"], check=True)
    STAMP.write_text(digest + "\n")


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    job, rest = argv[0], argv[1:]
    jobs = {
        "setup": [],
        "reproduce": [str(PYTHON), "-m", "mrff", "reproduce", *rest],
        "test": [str(PYTHON), "-m", "pytest", "-n", "2", *rest],
        "bench": [str(PYTHON), "-m", "benchmarks", *rest],
        "lint": [str(BIN / "ruff"), "check", "src", "tests", "benchmarks", *rest],
    }
    if job not in jobs:
        print(f"dev.py: unknown job {job!r}; choose from {', '.join(jobs)}", file=sys.stderr)
        return 2
    _setup()
    if not jobs[job]:
        return 0
    return subprocess.run(jobs[job], cwd=ROOT).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
