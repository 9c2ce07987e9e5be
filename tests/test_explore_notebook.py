"""``notebooks/explore.ipynb`` on a fresh clone: no traces, no runs, every cell runs and nothing stray prints.

The notebook runs under papermill with ``AVLIB_ROOT`` at a temporary root holding only ``params.yaml`` and an
empty ``data/``, so it must record its own stand-in trace and say how to train the policy it cannot show.
"""

from __future__ import annotations

import os
import re
import shutil
import sys
from pathlib import Path

import nbformat
import papermill
import pytest

from avlib import paths

pytestmark = pytest.mark.slow

STRAY = ("pybullet build time", "argv[0]=")


def _text(output: dict) -> str:
    if output.get("output_type") == "stream":
        return output["text"]
    return "\n".join(str(v) for k, v in output.get("data", {}).items() if k.startswith("text/"))


@pytest.fixture(scope="module")
def clone(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("clone")


@pytest.fixture(scope="module")
def executed(clone: Path) -> nbformat.NotebookNode:
    root = clone
    shutil.copy2(paths.PARAMS, root / "params.yaml")
    (root / "data").mkdir()
    out = root / "explore.ipynb"
    with pytest.MonkeyPatch.context() as mp:  # the kernel inherits this process's environment
        mp.setenv("AVLIB_ROOT", str(root))
        mp.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
        mp.delenv("MPLBACKEND", raising=False)  # the notebook's inline backend, so figures become cell outputs
        papermill.execute_notebook(paths.ROOT / "notebooks/explore.ipynb", out, cwd=root, kernel_name="python3",
                                   progress_bar=False)
    return nbformat.read(out, as_version=4)


def test_every_cell_runs_without_pipeline_outputs(executed: nbformat.NotebookNode) -> None:
    code = [c for c in executed.cells if c.cell_type == "code"]
    assert all(o.output_type != "error" for c in code for o in c.outputs)
    text = "\n".join(_text(o) for c in code for o in c.outputs)
    assert "recording of road1_dusk_glare in data/explore/" in text
    assert "make reproduce" in text


def test_the_racecar_cell_draws_a_picture(executed: nbformat.NotebookNode) -> None:
    cell = next(c for c in executed.cells if "racecar_views" in c.source)
    assert any("image/png" in o.get("data", {}) for o in cell.outputs)


def test_no_stray_library_output(executed: nbformat.NotebookNode) -> None:
    text = "\n".join(_text(o) for c in executed.cells if c.cell_type == "code" for o in c.outputs)
    assert not [s for s in STRAY if s in text], text


def test_the_obstacle_drive_shows_only_steps_it_reaches(clone: Path, executed: nbformat.NotebookNode) -> None:
    from avlib import explore

    stand_in = clone / "data/explore" / f"road1_dusk_glare-{explore.STAND_IN_SECONDS:g}s"
    views = explore.obstacle_views(stand_in, max_steps=300)
    title, _ = views[0]
    match = re.match(r"straight drive: out of lane at step (\d+) \| step 0:", title)
    assert match, title
    steps = [int(m[1]) for label, _ in views if (m := re.search(r"step (\d+): obstacle", label))]
    assert steps[0] == 0 and steps[-1] == int(match[1]) < 300 and steps == sorted(set(steps))


def test_the_notebook_is_committed_as_jupyterlab_saves_it() -> None:
    """Opening it in JupyterLab (which autosaves) leaves ``git status`` clean: the file is in the Jupyter server's
    layout and already holds the metadata the kernel fills in."""
    from ipykernel.ipkernel import IPythonKernel

    path = paths.ROOT / "notebooks/explore.ipynb"
    nb = nbformat.read(path, as_version=4)
    assert nb.metadata.language_info == IPythonKernel.language_info
    assert nb.metadata.kernelspec == {"display_name": "Python 3", "language": "python", "name": "python3"}
    assert path.read_text() == nbformat.writes(nb) + "\n"
