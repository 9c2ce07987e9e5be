"""What the console shows of the commands a runner starts (``dvc repro``, a stage's papermill): not papermill's
framing or the tracebacks of a failing notebook, only the one-line error at their end, and where the full output is.

A notebook that raises prints papermill's own traceback, then IPython's of the cell (~70 lines); the last line,
``RunsError: <file>: <what is wrong>``, is the one that matters. Everything still goes to the log.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

TRACEBACK = "Traceback (most recent call last)"
ERROR_LINE = re.compile(r"^(?:[A-Za-z_]\w*\.)*[A-Za-z_]\w*: \S")
"""An exception's own line (``RunsError: data/runs/...``, ``avlib.io.OutputError: ...``)."""
FRAMING = re.compile(r"^(Input Notebook: |Output Notebook: |Executing notebook with kernel|Executing Cell \d+-+$|"
                     r"Ending Cell \d+-+$|\[IPKernelApp\] |papermill\.exceptions\.|-{20,}$|Exception encountered at )")
"""papermill's lines around every cell and its failure."""


def is_error_line(text: str) -> bool:
    """Whether ``text`` is an exception's message line, not a traceback frame, papermill's wrapper or its framing."""
    return bool(ERROR_LINE.match(text)) and TRACEBACK not in text and not FRAMING.match(text)


def is_noise(text: str) -> bool:
    """papermill's framing or a traceback header: never shown on the console."""
    return bool(FRAMING.match(text)) or TRACEBACK in text


class Shown:
    """Decides line by line what the console shows of a command's output (all of it goes to the log)."""

    def __init__(self) -> None:
        self.in_traceback = False

    def __call__(self, line: str) -> bool:
        text = line.rstrip("\n")
        if text.startswith(TRACEBACK) or text.startswith("papermill.exceptions."):
            self.in_traceback = True
            return False
        if self.in_traceback:
            if is_error_line(text):  # the exception's own line ends the traceback
                self.in_traceback = False
                return True
            return False
        return not is_noise(text)


def run_shown(cmd: list[str], cwd: Path, env: dict[str, str], log: Path, stop_wait_s: float = 10.0) -> int:
    """Run ``cmd``: its whole output (stdout and stderr) to ``log``, what :class:`Shown` keeps to the console, and
    on a failure the log's path; returns the exit status. On Ctrl-C (which reaches ``cmd`` too) it gets
    ``stop_wait_s`` to stop and let go of its locks before it is killed; then the ``KeyboardInterrupt`` goes on."""
    log.parent.mkdir(parents=True, exist_ok=True)
    shown = Shown()
    with log.open("w") as fh, subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE,
                                               stderr=subprocess.STDOUT, text=True, errors="replace") as proc:
        assert proc.stdout is not None
        try:
            for line in proc.stdout:
                fh.write(line)
                fh.flush()
                if shown(line):
                    print(line, end="", flush=True)
        except KeyboardInterrupt:
            try:
                proc.wait(timeout=stop_wait_s)
            except subprocess.TimeoutExpired:
                proc.kill()
            raise
    if proc.returncode:
        print(f"full output: {log}", file=sys.stderr, flush=True)
    return proc.returncode
