"""Reading the files of a scene folder without trusting them: sizes checked before reading, ``.npz`` arrays checked
from their headers before anything is allocated, and one line naming the file for whatever is wrong."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np

from avlib.schema import QUOTE_LIMIT, quote

MAX_NPZ_BYTES = 256 << 20
"""Largest ``.npz`` grid archive."""


class SceneFolderError(ValueError):
    """A Racecar-Gym scene folder is missing a file or has one that cannot be used; the message names it."""


def clip(text: str) -> str:
    """The first line of ``text``, cut to :data:`QUOTE_LIMIT` characters: what error messages show of a text."""
    line = text.splitlines()[0] if text else ""
    return line if len(line) <= QUOTE_LIMIT and line == text else line[:QUOTE_LIMIT - 3] + "..."


def check_size(path: Path, limit: int, what: str) -> None:
    """Refuse a file larger than ``limit`` bytes before reading it."""
    size = path.stat().st_size
    if size > limit:
        raise SceneFolderError(f"{path}: {size:,} bytes, over the {limit:,}-byte limit for a scene {what}; "
                               "this is not a Racecar-Gym scene file")


def npz_headers(path: Path, keys: tuple[str, ...], max_cells: int, advice: str) -> dict[str, tuple[int, ...]]:
    """Shapes of the arrays ``keys`` in the ``.npz`` file ``path``, from their headers alone (no data is read).

    Each array must hold numbers (bool, int, float) and at most ``max_cells`` of them (else the error ends with
    ``advice``).
    """
    if not path.is_file():
        raise SceneFolderError(f"{path}: missing (named in the scene's .yml)")
    check_size(path, MAX_NPZ_BYTES, "grid archive (.npz)")
    try:
        with zipfile.ZipFile(path) as archive:
            members = {name.removesuffix(".npy"): name for name in archive.namelist()}
            missing = [k for k in keys if k not in members]
            if missing:
                raise SceneFolderError(f"{path}: missing array(s) {', '.join(missing)}; found "
                                       f"{clip(', '.join(members)) or 'none'}; expected {', '.join(keys)}")
            shapes = {}
            for key in keys:
                shape, dtype = _npy_header(archive, members[key])
                _check_array(path, key, shape, dtype, max_cells, advice)
                shapes[key] = shape
            return shapes
    except SceneFolderError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise SceneFolderError(f"{path}: not a readable .npz archive ({clip(str(exc))})") from None


def _npy_header(archive: zipfile.ZipFile, member: str) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype from the header of one ``.npy`` member."""
    fmt = np.lib.format
    with archive.open(member) as fp:
        version = fmt.read_magic(fp)
        read = {(1, 0): fmt.read_array_header_1_0, (2, 0): fmt.read_array_header_2_0}.get(version)
        if read is None:
            raise ValueError(f"unsupported .npy format version {version}")
        shape, _, dtype = read(fp)
    return shape, dtype


def _check_array(path: Path, key: str, shape: tuple[int, ...], dtype: np.dtype, max_cells: int, advice: str) -> None:
    """Refuse an array of non-numbers or of more than ``max_cells`` cells, before it is allocated."""
    if dtype.kind not in "biuf":
        raise SceneFolderError(f"{path}: '{key}' holds {quote(str(dtype))} values; scene grids hold numbers")
    cells = math.prod(shape)
    if cells > max_cells:
        raise SceneFolderError(f"{path}: '{key}' has shape {quote(shape)} = {cells:,} cells, over the {max_cells:,}-cell "
                               f"limit; {advice}")


def load_npz(path: Path, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The arrays ``keys`` of ``path`` (call :func:`npz_headers` first: it bounds what this allocates)."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {k: np.asarray(npz[k]) for k in keys}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise SceneFolderError(f"{path}: not a readable .npz archive ({clip(str(exc))})") from None
