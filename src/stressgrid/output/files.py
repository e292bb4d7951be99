"""Safe output files: every writer of stressgrid (and refdem) goes through here.

A file is written under a hidden temporary name in its target directory and appears under its
final name only once it is complete:

* ``overwrite=False``: the final name is taken with a hard link, which the operating system makes
  atomically and refuses if the name exists. Of two processes writing one path, one wins and the
  other gets :class:`OutputExistsError`; nothing the user had is touched.
* ``overwrite=True``: the complete file replaces the old one atomically (``os.replace``).

A write that fails (an exception, Ctrl-C) removes its temporary file and leaves the final name as
it was.

Examples
--------
>>> import pathlib, tempfile
>>> from stressgrid.output.files import atomic_output
>>> target = pathlib.Path(tempfile.mkdtemp()) / "table.csv"
>>> with atomic_output(target) as tmp:
...     _ = tmp.write_text("a,b\\n1,2\\n")
>>> target.read_text()
'a,b\\n1,2\\n'
>>> with atomic_output(target) as tmp:        # doctest: +ELLIPSIS
...     _ = tmp.write_text("new")
Traceback (most recent call last):
...
stressgrid.output.files.OutputExistsError: .../table.csv: exists; not overwritten (use --force or overwrite=True)
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
from pathlib import Path

from ..errors import InputError

__all__ = ["OutputExistsError", "check_target", "check_targets", "atomic_output", "publish",
           "temporary_name", "write_csv"]


class OutputExistsError(InputError):
    """An output file exists and ``overwrite`` (``--force``) was not given."""

    def __init__(self, path):
        self.path = Path(path)
        super().__init__(f"{self.path}: exists; not overwritten (use --force or overwrite=True)")


def check_target(path, overwrite=False, suffixes=None) -> Path:
    """Refuse early (before any work) a target that exists, is a directory, or has the wrong
    suffix; create its parent directory. The final test is made again when the file is
    published, so this check is advisory, not a lock."""
    p = Path(path)
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise InputError(f"{p}: expected a file name ending in {' or '.join(suffixes)}")
    if p.is_dir():
        raise InputError(f"{p}: is a directory, expected a file name")
    if p.exists() and not overwrite:
        raise OutputExistsError(p)
    parent = p.parent
    if parent.exists() and not parent.is_dir():
        raise InputError(f"{parent}: is a file, expected a directory for {p.name}")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{parent}: cannot create the output directory "
                         f"({exc.strerror or exc})") from None
    if not os.access(parent, os.W_OK):
        raise InputError(f"{parent}: not writable, cannot write {p.name}")
    return p


def check_targets(paths, overwrite=False) -> list:
    """:func:`check_target` for every path of a command with several outputs, before any is
    written; the same path twice is an error too."""
    seen = {}
    out = []
    for p in paths:
        if p is None:
            continue
        q = check_target(p, overwrite)
        key = os.path.abspath(q)
        if key in seen:
            raise InputError(f"{q}: named twice as an output")
        seen[key] = True
        out.append(q)
    return out


def temporary_name(path) -> Path:
    """A hidden, unique temporary name beside ``path`` (same directory, same suffix)."""
    p = Path(path)
    return p.with_name(f".{p.stem}.{os.getpid()}-{secrets.token_hex(4)}.tmp{p.suffix}")


def publish(tmp, path, overwrite=False) -> Path:
    """Give the complete file ``tmp`` its final name ``path`` (see the module docstring)."""
    tmp, p = Path(tmp), Path(path)
    if overwrite:
        if p.is_dir():
            raise InputError(f"{p}: is a directory, expected a file name")
        os.replace(tmp, p)
        return p
    try:
        os.link(tmp, p)
    except FileExistsError:
        _unlink(tmp)
        raise OutputExistsError(p) from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV,
                             errno.EMLINK):
            _unlink(tmp)
            raise
        # a file system without hard links: claim the name exclusively, then replace it
        try:
            fd = os.open(p, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            _unlink(tmp)
            raise OutputExistsError(p) from None
        os.close(fd)
        os.replace(tmp, p)
        return p
    _unlink(tmp)
    return p


def _unlink(p):
    with contextlib.suppress(FileNotFoundError):
        os.unlink(p)


@contextlib.contextmanager
def atomic_output(path, overwrite=False, suffixes=None):
    """Context manager yielding a temporary path to write; on success the file is published
    under ``path``; on any exception (KeyboardInterrupt too) the temporary file is removed."""
    p = check_target(path, overwrite, suffixes)
    tmp = temporary_name(p)
    try:
        yield tmp
        if not tmp.exists():
            raise InputError(f"{p}: the writer produced no file")
    except OSError as exc:
        _unlink(tmp)
        raise InputError(f"{p}: cannot write the file ({exc.strerror or exc})") from None
    except BaseException:
        _unlink(tmp)
        raise
    publish(tmp, p, overwrite)


def write_csv(table, path, overwrite=False):
    """A DataFrame as CSV through :func:`atomic_output`, by pyarrow's writer: every float in
    its shortest exact form (it reads back to the same double), about ten times faster than
    pandas' formatting (a 200-frame series of 1,000 cells: 0.7 s against 6 s)."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    with atomic_output(path, overwrite) as tmp:
        pa_csv.write_csv(pa.Table.from_pandas(table, preserve_index=False), str(tmp))
    return Path(path)
