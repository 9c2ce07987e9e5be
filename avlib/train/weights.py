"""A run's final policy as a small file that ships with the run: ``policy.safetensors`` in its run folder.

The checkpoint (``checkpoint.pt``, under ``data/checkpoints`` for a pipeline run) holds everything a resume needs
and is never committed. When the policy's weights are small (the strided CNN's: 3.6 MB), a finished run also
writes them, with the run's spec (``avlib train``; in the pipeline trial slot 0 of each configuration, the slot
that records the evaluation video), in the safetensors format: an 8-byte little-endian
header length, a JSON header naming each tensor's dtype, shape and byte range (and ``__metadata__``, strings
only: here the spec), then the raw little-endian bytes. It is data only (never pickle), so reading it runs no
code, and any safetensors reader opens it. :func:`avlib.rollout.load_policy` drives it when the checkpoint is not
on the machine, so a fresh clone's committed run shows its trained policy.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

from avlib import io as avio
from avlib import paths

"""The file's name in the run folder."""
MAX_SHIPPED_BYTES = 4 * 2**20
"""Larger policies (the AC-ViT's, ResNet50's) are not written: they stay in the checkpoint only."""
FORMAT = "avlib-policy-1"
"""``__metadata__.format`` of the files written here."""
MAX_HEADER_BYTES = 1 << 20
"""A longer header is not one of these files (its length field is read before anything else)."""
_DTYPES = {"F64": "float64", "F32": "float32", "F16": "float16", "BF16": "bfloat16", "I64": "int64",
           "I32": "int32", "I16": "int16", "I8": "int8", "U8": "uint8", "BOOL": "bool"}


def write(path: Path, tensors: dict[str, Any], metadata: dict[str, str]) -> None:
    """Write ``tensors`` (name to torch tensor) and ``metadata`` to ``path`` in the safetensors format,
    atomically."""
    import torch

    names = {getattr(torch, v): k for k, v in _DTYPES.items()}
    header: dict[str, Any] = {"__metadata__": metadata}
    blobs, offset = [], 0
    for name in sorted(tensors):
        tensor = tensors[name].detach().to("cpu").contiguous()
        data = tensor.reshape(-1).view(torch.uint8).numpy().tobytes() if tensor.numel() else b""
        header[name] = {"dtype": names[tensor.dtype], "shape": list(tensor.shape),
                        "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)  # the data starts 8-byte aligned
    with avio.atomic_open(path, "wb") as fh:
        fh.write(struct.pack("<Q", len(text)) + text + b"".join(blobs))


def read(path: Path) -> tuple[dict[str, str], dict[str, Any]]:
    """``(metadata, tensors)`` of a safetensors file.

    Raises:
        ValueError: the file is not a well-formed safetensors file (one line naming it and what is wrong).
    """
    import torch

    raw = Path(path).read_bytes()
    bad = f"{path}: is not a safetensors file of a policy"
    if len(raw) < 8:
        raise ValueError(f"{bad} (shorter than its header length)")
    (size,) = struct.unpack("<Q", raw[:8])
    if size > min(MAX_HEADER_BYTES, len(raw) - 8):
        raise ValueError(f"{bad} (header length {size} does not fit the file)")
    try:
        header = json.loads(raw[8:8 + size])
    except ValueError:
        raise ValueError(f"{bad} (its header is not JSON)") from None
    if not isinstance(header, dict):
        raise ValueError(f"{bad} (its header is not a JSON object)")
    metadata = header.pop("__metadata__", {}) or {}
    data = memoryview(raw)[8 + size:]
    tensors = {}
    for name, entry in header.items():
        try:
            dtype = getattr(torch, _DTYPES[entry["dtype"]])
            shape = [int(n) for n in entry["shape"]]
            begin, end = (int(n) for n in entry["data_offsets"])
            count = 1
            for n in shape:
                count *= n
            if not 0 <= begin <= end <= len(data) or end - begin != count * torch.empty(0, dtype=dtype).element_size():
                raise ValueError
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{bad} (tensor {name!r}: bad dtype, shape or byte range)") from None
        chunk = bytes(data[begin:end])
        tensors[name] = (torch.frombuffer(bytearray(chunk), dtype=dtype).reshape(shape) if chunk
                         else torch.empty(shape, dtype=dtype))
    if not isinstance(metadata, dict) or not all(isinstance(v, str) for v in metadata.values()):
        raise ValueError(f"{bad} (its __metadata__ is not a map of strings)")
    return metadata, tensors


def export_policy(weights: dict[str, Any], spec: dict[str, Any], run_dir: Path) -> Path | None:
    """Write a final policy's ``weights`` (its state dict) and the run's ``spec`` to ``run_dir/policy.safetensors``
    when they take at most :data:`MAX_SHIPPED_BYTES`; returns the file, or ``None`` (too large: not written, and any
    older file removed, so what is there always is this run's policy)."""
    size = sum(t.numel() * t.element_size() for t in weights.values())
    path = Path(run_dir) / paths.RUN_WEIGHTS
    if size > MAX_SHIPPED_BYTES:
        path.unlink(missing_ok=True)
        return None
    write(path, dict(weights), {"format": FORMAT, "spec": json.dumps(spec, sort_keys=True)})
    return path


def read_policy(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(spec, weights)`` of a file :func:`export_policy` wrote.

    Raises:
        ValueError: not such a file (one line naming it).
    """
    metadata, tensors = read(path)
    if metadata.get("format") != FORMAT:
        raise ValueError(f"{path}: is not an avlib policy file (its __metadata__.format is not {FORMAT!r})")
    try:
        spec = json.loads(metadata["spec"])
    except (KeyError, ValueError):
        raise ValueError(f"{path}: its __metadata__.spec is missing or not JSON") from None
    return spec, tensors


def export_checkpoint(checkpoint_path: Path, run_dir: Path) -> Path | None:
    """:func:`export_policy` of the final policy in a run's checkpoint; prints one line when it is too large."""
    import torch

    from avlib.train import checkpoint

    state = checkpoint.load(Path(checkpoint_path), torch.device("cpu"))
    shipped = export_policy(state["policy"], state["spec"], run_dir)
    if shipped is None:
        print(f"the final policy is over {MAX_SHIPPED_BYTES // 2**20} MB: not written to "
              f"{paths.portable(Path(run_dir) / paths.RUN_WEIGHTS)}; it stays in {paths.portable(checkpoint_path)}",
              flush=True)
    return shipped
