"""One digest for every cache key: the hash of values, arrays and files' contents.

Every cache of derived data (genset maps, DP solutions, report parts) keys its entries
with :func:`digest`, so that equal inputs give equal keys and any change of a value, an
array, a file's content or the model's source gives another key.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["digest", "files_digest"]


def _update(h: Any, part: Any) -> None:
    if isinstance(part, np.ndarray):
        a = np.ascontiguousarray(part)
        h.update(f"ndarray:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    elif isinstance(part, bytes | bytearray):
        h.update(b"bytes:" + bytes(part))
    else:
        h.update(json.dumps(part, sort_keys=True, default=str).encode())
    h.update(b"\x00")


def digest(*parts: Any, length: int = 16) -> str:
    """A hex digest of ``parts``: JSON-able values, numpy arrays (dtype, shape and bytes)
    or bytes, in order. ``length`` hex characters are kept."""
    h = hashlib.sha256()
    for part in parts:
        _update(h, part)
    return h.hexdigest()[:length]


def files_digest(paths: Iterable[str | Path], length: int = 16) -> str:
    """A hex digest of the files' names and contents (e.g. a package's source)."""
    h = hashlib.sha256()
    for p in sorted(Path(x) for x in paths):
        h.update(p.name.encode() + b"\x00")
        h.update(p.read_bytes())
        h.update(b"\x00")
    return h.hexdigest()[:length]
