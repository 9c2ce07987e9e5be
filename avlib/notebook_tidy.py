"""Executed notebooks as a pure function of their inputs, and a one-line summary of each on the console.

Papermill records when each cell ran and how long it took (``metadata.papermill``, nbclient's
``metadata.execution``) and gives its injected parameters cell a random id, so the executed copy of a notebook
changes on every run even when nothing else does. :func:`tidy` removes those, so a stage that reruns with the
same inputs writes the same bytes and DVC records the same hash. ``python -m avlib.notebook_tidy NOTEBOOK...``
(the last command of the analysis and paper stages) tidies each file in place and prints its summary: the
lines the notebook printed and a count of the tables and figures it shows, not the tables themselves.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

from avlib.io import write_text

TIMING_KEYS = ("start_time", "end_time", "duration")
"""Papermill's timings, in the notebook's and in each cell's ``metadata.papermill``."""
PRINTED = "  | "
"""How a line the notebook printed starts in its summary."""
COUNTS = re.compile(r"^\S+\.ipynb: ran \d+ code cells; ")
"""The summary's last line."""
INJECTED = "injected-parameters"
"""Papermill's tag of the cell it adds with the parameters; also the id that cell gets here."""


def tidy(nb: dict) -> dict:
    """``nb`` (an executed notebook as JSON) without timings and with a fixed id for the injected cell."""
    for holder in [nb, *nb.get("cells", [])]:
        meta = holder.get("metadata", {})
        meta.pop("execution", None)
        for key in TIMING_KEYS:
            meta.get("papermill", {}).pop(key, None)
    for cell in nb.get("cells", []):
        if INJECTED in cell.get("metadata", {}).get("tags", []):
            cell["id"] = INJECTED
    return nb


def dumps(nb: dict) -> str:
    """A notebook as the Jupyter server writes it (nbformat's layout: one-space indents, sorted keys)."""
    return json.dumps(nb, indent=1, sort_keys=True, ensure_ascii=False) + "\n"


def summary(nb: dict, name: str) -> list[str]:
    """What the notebook showed, in a few lines: the text it printed, then how many tables and figures."""
    printed, tables, figures = [], 0, 0
    for cell in nb.get("cells", []):
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if out.get("output_type") == "stream" and out.get("name") == "stdout":
                text = out.get("text", "")
                printed += ("".join(text) if isinstance(text, list) else text).splitlines()
            elif "image/png" in data or "image/svg+xml" in data:
                figures += 1
            elif "<table" in "".join(data.get("text/html", "")):
                tables += 1
    return [*(f"{PRINTED}{line}" for line in printed if line.strip()),
            f"{name}: ran {sum(c.get('cell_type') == 'code' for c in nb.get('cells', []))} code cells; shows {tables} "
            f"tables and {figures} figures (open the notebook to see them)"]


def is_summary(line: str) -> bool:
    """Whether a console line is one of :func:`summary`'s (to pick them out of a stage's log)."""
    return line.startswith(PRINTED) or COUNTS.match(line) is not None


def tidy_file(path: str | Path) -> list[str]:
    """Tidy the notebook at ``path`` in place (atomically); returns its summary lines."""
    path = Path(path)
    nb = tidy(json.loads(path.read_text()))
    write_text(path, dumps(nb))
    return summary(nb, str(path))


def main(argv: list[str] | None = None) -> int:
    """Tidy every notebook named in ``argv`` and print its summary; returns the exit status."""
    for name in sys.argv[1:] if argv is None else argv:
        for line in tidy_file(name):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
