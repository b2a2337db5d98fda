"""Checkpoints: one safetensors file holding tensors plus JSON metadata, written atomically.

A checkpoint stores a nested *state*: a dict whose leaves are tensors, numpy arrays or JSON values (numbers,
strings, lists, dicts, None). Tensors and arrays go to the safetensors payload under dotted keys; everything else
goes to a JSON document in the safetensors header. Loading never unpickles anything, so a checkpoint cannot run
code. The metadata records the kind of object saved, a fingerprint of its configuration (so loading a checkpoint
into a different config is a clear error instead of a silent mismatch) and the file name it was saved under, and
a SHA-256 digest over all of it: every tensor (names, dtypes, shapes and bytes) and the whole JSON header (the
RNG states, counters and optimiser state among the state's JSON values, the kind, fingerprint and file name).
The digest is checked on every load, so a flipped bit or an edited digit is an error instead of a silently
different run, and a checkpoint copied or renamed to another file name is refused.

Checkpoints of earlier formats load with the checks they carry: ``ctma-checkpoint-v2`` (a digest of the tensors
only) and ``ctma-checkpoint-v1`` (no digest); see docs/safety.md.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load as safetensors_load
from safetensors.torch import save as safetensors_save

from ctma.io.files import atomic_write_bytes

FORMAT = "ctma-checkpoint-v3"
_TENSOR_DIGEST_FORMAT = "ctma-checkpoint-v2"  # its digest covers the tensors only
_LEGACY_FORMATS = (_TENSOR_DIGEST_FORMAT, "ctma-checkpoint-v1")  # v1: written before any digest existed
_META_KEY = "ctma"
_ARRAY_TAG = "__ndarray__"
_TENSOR_TAG = "__tensor__"
_EPISODE_NAME_RE = re.compile(r"^ep(\d{6,})\.safetensors$")  # a run directory's checkpoint (ctma.io.runs)


class CheckpointError(ValueError):
    """A checkpoint is missing, truncated, of another kind or from another configuration."""


def config_fingerprint(config: Any) -> str:
    """A short stable hash of a JSON-able config (a dict, or a pydantic model)."""
    if hasattr(config, "model_dump"):
        config = config.model_dump(mode="json")
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def save_checkpoint(path: str | Path, state: dict[str, Any], *, kind: str, fingerprint: str = "") -> None:
    """Write ``state`` to ``path`` atomically.

    Args:
        path: The checkpoint file (conventionally ``*.safetensors``).
        state: Nested dict of tensors, numpy arrays and JSON values.
        kind: What the state is (e.g. ``"trainer"``); checked on load.
        fingerprint: The config fingerprint (see :func:`config_fingerprint`); checked on load.
    """
    path = Path(path)
    tensors: dict[str, torch.Tensor] = {}
    skeleton = _split(state, "", tensors)
    header: dict[str, Any] = {
        "format": FORMAT, "kind": kind, "fingerprint": fingerprint, "file": path.name, "state": skeleton,
    }
    header["sha256"] = checkpoint_digest(tensors, header)
    payload = safetensors_save(tensors, metadata={_META_KEY: json.dumps(header)})
    atomic_write_bytes(path, payload)


def load_checkpoint(
    path: str | Path, *, kind: str | None = None, fingerprint: str | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Args:
        path: The checkpoint file.
        kind: If given, the kind the checkpoint must have.
        fingerprint: If given, the config fingerprint the checkpoint must have.

    Returns:
        ``(state, header)``: the nested state and the header (format, kind, fingerprint, file name, digest).

    Raises:
        CheckpointError: If the file is missing, truncated or corrupt (its tensors or header do not match the
            SHA-256 digest in its header), saved under another file name, not a ctma checkpoint, or of another
            kind or configuration.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    data = path.read_bytes()
    try:
        tensors = safetensors_load(data)
        header = _read_header(data)
    except (SafetensorError, ValueError, json.JSONDecodeError, OSError) as error:
        raise CheckpointError(f"checkpoint {str(path)!r} is truncated or corrupt ({error})") from None
    if header.get("format") not in (FORMAT, *_LEGACY_FORMATS):
        raise CheckpointError(f"{str(path)!r} is not a ctma checkpoint (format {header.get('format')!r})")
    expected = {FORMAT: checkpoint_digest, _TENSOR_DIGEST_FORMAT: lambda t, h: tensor_digest(t)}.get(header["format"])
    if expected is not None and expected(tensors, header) != header.get("sha256"):
        raise CheckpointError(
            f"checkpoint {str(path)!r} is corrupt: what it holds does not match the SHA-256 digest in its header "
            "(a changed tensor, RNG state, counter or other value); delete it (a run then resumes from its "
            "previous checkpoint) or restore it from a copy"
        )
    _check_own_name(path, header)
    if kind is not None and header["kind"] != kind:
        raise CheckpointError(f"checkpoint {str(path)!r} holds a {header['kind']!r}, expected a {kind!r}")
    if fingerprint is not None and header["fingerprint"] != fingerprint:
        raise CheckpointError(
            f"checkpoint {str(path)!r} comes from another configuration (fingerprint {header['fingerprint']}, "
            f"this config's is {fingerprint}); resume with the run's own config"
        )
    state = _join(header.pop("state"), tensors)
    return state, header


def checkpoint_digest(tensors: dict[str, torch.Tensor], header: dict[str, Any]) -> str:
    """SHA-256 (hex) over the tensors (:func:`tensor_digest`) and every header entry but ``sha256`` itself, as
    canonical JSON (sorted keys, no spaces)."""
    entries = {key: value for key, value in header.items() if key != "sha256"}
    text = json.dumps(entries, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(f"{tensor_digest(tensors)}\0{text}".encode()).hexdigest()


def _check_own_name(path: Path, header: dict[str, Any]) -> None:
    """Refuse a checkpoint read under another file name than it was saved as (copied or renamed): a run
    directory's checkpoint is found by its name, ``epNNNNNN.safetensors``, the episode it holds."""
    saved_as = header.get("file")
    if saved_as is None:  # an earlier format: its state's episode, where it records one, must match the name
        match = _EPISODE_NAME_RE.match(path.name)
        episode = header.get("state", {}).get("episode") if isinstance(header.get("state"), dict) else None
        if match is None or not isinstance(episode, int) or episode == int(match.group(1)):
            return
        saved_as = f"ep{episode:06d}.safetensors"
    if saved_as != path.name:
        raise CheckpointError(
            f"checkpoint {str(path)!r} was saved as {saved_as!r} (it was copied or renamed, and holds that "
            f"file's state); delete it, or give it back its own name"
        )


def tensor_digest(tensors: dict[str, torch.Tensor]) -> str:
    """SHA-256 (hex) over every tensor's name, dtype, shape and bytes, in name order."""
    digest = hashlib.sha256()
    for name in sorted(tensors):
        tensor = tensors[name].detach().cpu().contiguous()
        digest.update(f"{name}\0{tensor.dtype}\0{tuple(tensor.shape)}\0".encode())
        if tensor.numel():
            digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()


def _read_header(data: bytes) -> dict[str, Any]:
    """The ctma JSON header stored in the safetensors metadata."""
    if len(data) < 8:
        raise ValueError("file shorter than a safetensors header")
    size = int.from_bytes(data[:8], "little")
    if size <= 0 or 8 + size > len(data):
        raise ValueError("header length beyond the end of the file")
    meta = json.loads(data[8 : 8 + size]).get("__metadata__") or {}
    if _META_KEY not in meta:
        raise ValueError("no ctma metadata in the header")
    return json.loads(meta[_META_KEY])


def _split(node: Any, prefix: str, tensors: dict[str, torch.Tensor]) -> Any:
    """Move tensor/array leaves of ``node`` into ``tensors``; return the JSON skeleton with references."""
    if isinstance(node, torch.Tensor):
        tensors[prefix] = node.detach().cpu().contiguous()
        return {_TENSOR_TAG: prefix}
    if isinstance(node, np.ndarray):
        tensors[prefix] = torch.from_numpy(np.ascontiguousarray(node))
        return {_ARRAY_TAG: prefix}
    if isinstance(node, dict):
        for key in node:
            if not isinstance(key, str):
                raise TypeError(f"checkpoint state keys must be strings, got {key!r} at {prefix or '(root)'}")
        return {key: _split(value, f"{prefix}.{key}" if prefix else key, tensors) for key, value in node.items()}
    if isinstance(node, (list, tuple)):
        return [_split(value, f"{prefix}.{i}", tensors) for i, value in enumerate(node)]
    if isinstance(node, (np.integer, np.floating, np.bool_)):
        return node.item()
    if node is None or isinstance(node, (bool, int, float, str)):
        return node
    raise TypeError(f"cannot store a {type(node).__name__} in a checkpoint (at {prefix or '(root)'})")


def _join(node: Any, tensors: dict[str, torch.Tensor]) -> Any:
    if isinstance(node, dict):
        if _TENSOR_TAG in node and len(node) == 1:
            return tensors[node[_TENSOR_TAG]]
        if _ARRAY_TAG in node and len(node) == 1:
            return tensors[node[_ARRAY_TAG]].numpy()
        return {key: _join(value, tensors) for key, value in node.items()}
    if isinstance(node, list):
        return [_join(value, tensors) for value in node]
    return node
