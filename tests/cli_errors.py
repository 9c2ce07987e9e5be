"""What every bad-input test of the command line checks: exit status 2 and one short line, no traceback."""

from __future__ import annotations

import pytest

from avlib import cli


def one_line_error(argv: list[str], capsys: pytest.CaptureFixture) -> str:
    """Run the CLI in-process; assert exit 2 with exactly one short stderr line and return it."""
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and len(err[0]) < 400, err[0]
    return err[0]
