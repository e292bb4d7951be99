"""Compressed inputs (.gz, .bz2, .xz, .zst): decompressed once into a temporary file that the
readers index and parse like any other (frame index, piece-by-piece parsing and byte-range
splits all work on it). Errors name the compressed file the user gave.

gzip goes through python-isal (Intel's igzip) when it is installed, several times faster than
zlib; bz2 and xz through the standard library; zstd through ``zstandard``.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

from ..errors import DISPLAY_NAMES, ReadError

__all__ = ["compression_of", "plain_path", "MAGIC"]

# magic bytes, name, how to open
MAGIC = ((b"\x1f\x8b", "gzip"), (b"BZh", "bzip2"), (b"\xfd7zXZ\x00", "xz"),
         (b"\x28\xb5\x2f\xfd", "zstd"))
PIECE = 1 << 24
_PLAIN = {}             # (path, size, mtime_ns) -> the decompressed temporary file
_TMPDIR = None


def compression_of(path) -> str | None:
    """'gzip', 'bzip2', 'xz' or 'zstd' when the file starts with that format's magic bytes."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError:
        return None
    for magic, name in MAGIC:
        if head.startswith(magic):
            return name
    return None


def _opener(name):
    if name == "gzip":
        try:
            from isal import igzip
            return igzip.open
        except ImportError:         # pragma: no cover - isal is a dependency
            import gzip
            return gzip.open
    if name == "bzip2":
        import bz2
        return bz2.open
    if name == "xz":
        import lzma
        return lzma.open
    try:
        import zstandard
    except ImportError:
        return None

    def open_zstd(fileobj, mode="rb"):
        return zstandard.ZstdDecompressor().stream_reader(fileobj, closefd=False)
    return open_zstd


def _tmpdir() -> Path:
    global _TMPDIR
    if _TMPDIR is None:
        _TMPDIR = Path(tempfile.mkdtemp(prefix="stressgrid-"))
        atexit.register(shutil.rmtree, _TMPDIR, True)
    return _TMPDIR


def plain_path(path) -> Path:
    """``path`` itself when it is not compressed; else its decompressed copy (made once per
    process, removed at exit), with a progress line for big files."""
    p = Path(path)
    name = compression_of(p)
    if name is None:
        return p
    st = p.stat()
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    if key in _PLAIN and _PLAIN[key].exists():
        return _PLAIN[key]
    opener = _opener(name)
    if opener is None:
        raise ReadError(p, f"is {name}-compressed and the zstandard package is not installed",
                        expected="pip install zstandard, or the decompressed file")
    from .._progress import Progress

    out = _tmpdir() / f"{len(_PLAIN)}_{p.name}"
    for suffix in (".gz", ".bz2", ".xz", ".zst", ".lzma"):
        if out.name.endswith(suffix):
            out = out.with_name(out.name[: -len(suffix)])
    total = st.st_size / 1e6
    done = 0
    # the bar counts the compressed bytes read (the decompressed size is not known in advance)
    with Progress(total, "MB", f"{p.name}: decompressing ", enabled=total > 100) as bar, \
            open(p, "rb") as raw_in:
        try:
            with opener(raw_in, "rb") as src, open(out, "wb") as dst:
                seen = 0
                while True:
                    data = src.read(PIECE)
                    if not data:
                        break
                    dst.write(data)
                    done += len(data)
                    at = raw_in.tell() / 1e6
                    bar.update(at - seen)
                    seen = at
        except (OSError, EOFError, ValueError) as exc:     # damaged or truncated stream
            out.unlink(missing_ok=True)
            raise ReadError(p, f"the {name} stream is damaged or truncated after "
                               f"{done:,} decompressed bytes ({exc})",
                            expected=f"a complete {name} file") from None
        except Exception as exc:
            out.unlink(missing_ok=True)
            if type(exc).__name__ == "ZstdError":
                raise ReadError(p, f"the zstd stream is damaged after {done:,} decompressed "
                                   f"bytes ({exc})", expected="a complete zstd file") from None
            raise
    _PLAIN[key] = out
    DISPLAY_NAMES[str(out)] = str(p)
    return out
