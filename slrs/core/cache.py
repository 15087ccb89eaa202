"""On-disk cache of built artefacts (npz), keyed by a hash of everything they depend on.

A file is trusted only if it names the same key and its arrays hash to the
checksum stored beside them; anything else (stale, truncated, corrupt) is
reported as a miss and rebuilt by the caller.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

CACHE_FORMAT = 1


def cache_dir() -> Path:
    """`$SLRS_CACHE_DIR`, else `~/.cache/slrs`."""
    return Path(os.environ.get("SLRS_CACHE_DIR", Path.home() / ".cache" / "slrs"))


def source_digest(*modules: str) -> str:
    """Hash of the source of the modules that produce a cached artefact.

    Part of every key, so editing the code that built a file invalidates it too.
    """
    from importlib.util import find_spec

    h = hashlib.sha256()
    for m in modules:
        spec = find_spec(m)
        if spec is None or spec.origin is None:
            raise ValueError(f"cannot hash module {m!r}: not found")
        h.update(Path(spec.origin).read_bytes())
    return h.hexdigest()


def make_key(*parts: str) -> str:
    h = hashlib.sha256(f"format={CACHE_FORMAT}".encode())
    for p in parts:
        h.update(b"\0" + p.encode())
    return h.hexdigest()


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode() + str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def path_for(name: str, key: str) -> Path:
    return cache_dir() / f"{name}-{key[:20]}.npz"


def save(name: str, key: str, arrays: dict[str, np.ndarray]) -> Path:
    """Write atomically (temp file + rename), so a killed process never leaves a half file."""
    path = path_for(name, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = dict(arrays)
    payload["__key__"] = np.array(key)
    payload["__checksum__"] = np.array(_checksum(arrays))
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp.npz")
    os.close(fd)
    np.savez(tmp, **payload)
    os.replace(tmp, path)
    return path


def load(name: str, key: str) -> dict[str, np.ndarray] | None:
    """The cached arrays, or None if missing, stale or corrupt."""
    path = path_for(name, key)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError):
        return None
    if str(data.pop("__key__", "")) != key:
        return None
    stored = str(data.pop("__checksum__", ""))
    if stored != _checksum(data):
        return None
    return data
