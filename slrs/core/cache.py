"""On-disk cache of built artefacts (npz), keyed by a hash of everything they depend on.

A file is trusted only if it names the same key and its arrays hash to the
checksum stored beside them; anything else (stale, truncated, corrupt) is
reported as a miss and rebuilt by the caller.

Keys hash what decides the arrays: the input arrays (array_digest) and the
source of every module of the packages that compute them (source_digest, which
walks the package folders, so a module added to one is covered without being
listed anywhere). The folder is capped (SLRS_CACHE_MAX_GB, default 10):
after each save the least recently used files go until the rest fit. A hit
refreshes a file's modification time, which is what "recently used" means here
(access times are often not kept by the file system). Processes that need the
same missing entry at once (pytest-xdist workers, parallel benchmark runs) build
it once: `building` holds a lock per entry while one of them loads or builds it.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import tempfile
import time
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slrs.core.errors import SlrsError

CACHE_FORMAT = 1


def cache_dir() -> Path:
    """`$SLRS_CACHE_DIR`, else `~/.cache/slrs`."""
    return Path(os.environ.get("SLRS_CACHE_DIR", Path.home() / ".cache" / "slrs"))


SOURCE_ROOT = Path(__file__).resolve().parents[2]  # the folder holding the slrs package


def source_files(*names: str, root: Path | None = None) -> list[Path]:
    """The source files of packages and modules given by dotted name ("slrs.geometry", "slrs.workspace").

    A package is its folder walked (every .py file, subpackages included), so a module added to it is
    found without being listed; a module is its file. `root` is the folder the names are found in
    (default: where this copy of slrs is installed)."""
    root = SOURCE_ROOT if root is None else Path(root)
    out: list[Path] = []
    for name in names:
        base = root.joinpath(*name.split("."))
        if base.is_dir() and (base / "__init__.py").is_file():
            out += sorted(p for p in base.rglob("*.py") if "__pycache__" not in p.parts)
        elif base.with_suffix(".py").is_file():
            out.append(base.with_suffix(".py"))
        else:
            raise ValueError(f"cannot hash {name!r}: no package or module of that name under {root}")
    return out


def source_digest(*names: str, root: Path | None = None) -> str:
    """Hash of the source of these packages and modules (see source_files): each file's path and bytes.

    Part of every key, so editing the code that built a file invalidates it too.
    """
    root = SOURCE_ROOT if root is None else Path(root)
    h = hashlib.sha256()
    for f in source_files(*names, root=root):
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    return h.hexdigest()


def array_digest(*arrays: object) -> str:
    """Hash of arrays (dtype, shape and bytes) and plain values, in order."""
    h = hashlib.sha256()
    for a in arrays:
        x = np.ascontiguousarray(np.asarray(a))
        h.update(str(x.dtype).encode() + str(x.shape).encode() + b"\0")
        h.update(x.tobytes())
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
    """Write atomically (temp file + rename), so a killed process never leaves a half file.

    A cache that cannot be written (read-only, SLRS_CACHE_DIR a file, the entry's name taken by a folder) is
    not an error: the caller already holds the arrays, so it goes on in memory after a one-line warning.
    """
    path = path_for(name, key)
    payload = dict(arrays)
    payload["__key__"] = np.array(key)
    payload["__checksum__"] = np.array(_checksum(arrays))
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp.npz")
        os.close(fd)
        np.savez(tmp, **payload)  # type: ignore[arg-type]  # numpy's stub reads ** as its allow_pickle flag
        os.replace(tmp, path)
        tmp = None
        evict(keep=path)
    except OSError as e:
        print(f"slrs: warning: cannot write the cache entry {path} ({e.strerror or e}); "
              "continuing without caching it", file=sys.stderr)
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
    return path


@contextlib.contextmanager
def building(name: str, key: str) -> Iterator[None]:
    """Hold the entry's lock while loading it or, on a miss, building and saving it: another process
    that needs the same entry waits, then loads what this one saved instead of building it again.

    An advisory lock (flock) on an empty file under the cache folder's `.locks/`, released when the
    process ends however it ends; where it cannot be taken (no flock on this platform, a cache folder
    that cannot be written) the caller goes on without it, as without a cache."""
    try:
        import fcntl
    except ImportError:  # not on POSIX: no lock, at worst the entry is built twice
        yield
        return
    f = None
    try:
        d = cache_dir() / ".locks"
        d.mkdir(parents=True, exist_ok=True)
        f = open(d / f"{name}-{key[:20]}.lock", "a")  # noqa: SIM115  # held across the yield
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if sys.stderr.isatty():  # a person at a terminal: say why nothing seems to happen
                print(f"slrs: another process is building the cache entry {name}-{key[:20]}; waiting for it",
                      file=sys.stderr)
            fcntl.flock(f, fcntl.LOCK_EX)
    except OSError:
        if f is not None:
            f.close()
        f = None
    try:
        yield
    finally:
        if f is not None:
            f.close()  # releases the lock


def load(name: str, key: str) -> dict[str, np.ndarray] | None:
    """The cached arrays, or None if missing, stale or corrupt."""
    path = path_for(name, key)
    if not path.is_file():
        return None
    try:
        with open(path, "rb") as f, np.load(f, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError, AttributeError, TypeError):
        return None  # a plain .npy (an ndarray, no .files / context manager), a truncated or foreign file
    if str(data.pop("__key__", "")) != key:
        return None
    stored = str(data.pop("__checksum__", ""))
    if stored != _checksum(data):
        return None
    try:
        os.utime(path)  # recently used: the LRU cap evicts by this time
    except OSError:
        pass
    return data


# -- housekeeping ---------------------------------------------------------------------------------

DEFAULT_MAX_GB = 10.0
PARTIAL_GRACE_S = 3600.0  # temporary files younger than this may still be being written: left alone


class CacheError(SlrsError):
    """A bad cache setting (SLRS_CACHE_MAX_GB) or argument."""


@dataclass(frozen=True)
class Entry:
    """One cache file: its path, artefact name (the part before the key), size and last use."""

    path: Path
    name: str
    bytes: int
    used: float  # modification time: written, or last loaded

    @property
    def age_days(self) -> float:
        return max(0.0, (time.time() - self.used) / 86400.0)


def max_bytes() -> int:
    """The size cap: `$SLRS_CACHE_MAX_GB` gigabytes (10 if unset; 0 disables the cap)."""
    raw = os.environ.get("SLRS_CACHE_MAX_GB", "").strip()
    if not raw:
        return int(DEFAULT_MAX_GB * 1e9)
    try:
        gb = float(raw)
    except ValueError:
        raise CacheError(f"SLRS_CACHE_MAX_GB={raw!r} is not a number of gigabytes") from None
    if not gb >= 0 or gb == float("inf"):
        raise CacheError(f"SLRS_CACHE_MAX_GB={raw!r} must be a finite number >= 0")
    return int(gb * 1e9)


def entries() -> list[Entry]:
    """Cache files (finished .npz, and temporary ones left over for an hour), least recently used first."""
    d = cache_dir()
    if not d.is_dir():
        return []
    out = []
    for p in d.iterdir():
        if not (p.is_file() and p.suffix == ".npz"):
            continue
        try:
            st = p.stat()
        except OSError:  # removed meanwhile by another process
            continue
        partial = p.name.endswith(".tmp.npz")
        if partial and time.time() - st.st_mtime < PARTIAL_GRACE_S:
            continue  # another process may be writing it right now
        name = "(unfinished)" if partial else p.name.rsplit("-", 1)[0]
        out.append(Entry(p, name, int(st.st_size), st.st_mtime))
    return sorted(out, key=lambda e: (e.used, e.path.name))


def clear(older_than_days: float | None = None) -> list[Entry]:
    """Delete cache files (only those unused for more than `older_than_days`, if given); returns them."""
    if older_than_days is not None and not older_than_days >= 0:
        raise CacheError(f"--older-than must be a number of days >= 0, got {older_than_days!r}")
    gone = []
    for e in entries():
        if older_than_days is not None and e.age_days <= older_than_days:
            continue
        try:
            e.path.unlink()
        except FileNotFoundError:
            continue
        gone.append(e)
    return gone


def evict(keep: Path | None = None, cap: int | None = None) -> list[Entry]:
    """Delete least recently used files until the folder fits the cap (never `keep`); returns them."""
    cap = max_bytes() if cap is None else cap
    if cap <= 0:
        return []
    files = entries()
    total = sum(e.bytes for e in files)
    gone = []
    for e in files:
        if total <= cap:
            break
        if keep is not None and e.path == keep:
            continue
        try:
            e.path.unlink()
        except FileNotFoundError:
            pass
        total -= e.bytes
        gone.append(e)
    return gone
