"""Checkpoints: every state array plus a JSON header in one ``.npz``, written atomically.

The header names the format and the method, so a foreign, truncated or corrupt file is refused with
a message naming the file (:class:`CheckpointError`), and a checkpoint restores the exact state
(arrays are stored bit for bit) so that a resumed run is identical to an uninterrupted one.
"""
from __future__ import annotations

import json
import tokenize
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from hybridshear.io.atomic import atomic_path
from hybridshear.errors import CheckpointError, SceneError  # noqa: F401 (re-exported)

FORMAT = "hybridshear.checkpoint/1"


def save_checkpoint(path: str | Path, method: str, header: dict[str, Any],
                    arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` and ``header`` to ``path`` atomically (the previous file survives a failure)."""
    meta = {"format": FORMAT, "method": method, **header}
    payload = {f"a_{k}": np.asarray(v) for k, v in arrays.items()}
    payload["__header__"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    try:
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **payload)
    except OSError as exc:
        raise CheckpointError(f"checkpoint {path}: cannot be written ({exc.strerror or exc}); "
                              f"the previous checkpoint is kept") from None


def load_checkpoint(path: str | Path, method: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a checkpoint; raise :class:`CheckpointError` naming the file if it is unusable."""
    path = Path(path)
    if not path.is_file():
        if path.exists():  # /dev/null, a FIFO (never opened: it could block), a folder
            raise CheckpointError(f"checkpoint {path}: is not a regular file; allowed a "
                                  f"checkpoint file")
        raise CheckpointError(f"checkpoint {path}: not found")
    try:
        with np.load(path, allow_pickle=False) as z:
            if "__header__" not in z.files:
                raise CheckpointError(f"checkpoint {path}: not a hybridshear checkpoint")
            header = json.loads(bytes(z["__header__"]).decode())
            arrays = {k[2:]: z[k] for k in z.files if k.startswith("a_")}
    except CheckpointError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, json.JSONDecodeError,
            UnicodeDecodeError, KeyError, NotImplementedError, SyntaxError, tokenize.TokenError,
            TypeError, OverflowError, MemoryError) as exc:
        # zipfile: "zip file version 17.3" from a flipped bit in the archive's header; numpy's
        # .npy header parser falls back to tokenize on a damaged header (TokenError)
        raise CheckpointError(f"checkpoint {path}: corrupt or truncated ({type(exc).__name__})"
                              ) from None
    if header.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path}: format {header.get('format')!r} is not {FORMAT}")
    if header.get("method") != method:
        raise CheckpointError(f"checkpoint {path}: written by {header.get('method')!r}, "
                              f"not {method!r}")
    return header, arrays
