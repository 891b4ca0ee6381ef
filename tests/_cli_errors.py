"""Shared check of the CLI's usage errors (imported by the ``reproduce`` tests)."""

from __future__ import annotations

import pytest

from mrff.cli import main


def assert_reproduce_usage_error(tmp_path, argv, message, capsys) -> None:
    """``mrff reproduce --out <tmp>/out *argv`` exits 2 with one error line naming
    ``message``, no traceback, and writes nothing."""
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as raised:
        raise SystemExit(main(["reproduce", "--out", str(out), *argv]))
    assert raised.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    error_lines = [line for line in err if "error" in line]
    assert len(error_lines) == 1 and message in error_lines[0], err
    assert "Traceback" not in "\n".join(err)
    assert not out.exists()
