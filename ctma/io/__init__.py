"""Files: checkpoints (atomic, safe to load, carrying everything a resume needs) and run directories."""

from ctma.io.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from ctma.io.files import atomic_write_bytes, atomic_write_text
from ctma.io.runs import RunDir, RunDirError

__all__ = [
    "CheckpointError",
    "RunDir",
    "RunDirError",
    "atomic_write_bytes",
    "atomic_write_text",
    "load_checkpoint",
    "save_checkpoint",
]
