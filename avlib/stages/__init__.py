"""What the pipeline notebooks call: one module per DVC stage, each a function of the validated parameters.

The notebooks stay thin (a parameters cell, one call, a plot); everything they do lives here, tested like the rest
of the package. A stage's module imports only what that stage runs, so each stage's ``dvc.yaml`` dependencies are
its notebook, its module and what that imports: :mod:`~avlib.stages.trace_prep`, :mod:`~avlib.stages.train`
(the ``train`` matrix), :mod:`~avlib.stages.analysis` and :mod:`~avlib.stages.paper`.
"""

from __future__ import annotations

from pathlib import Path


def show_image(path: str | Path) -> None:
    """Display a PNG inline in a notebook."""
    from IPython.display import Image, display

    display(Image(filename=str(path)))
