"""refdem's errors, how the command line tells a user's error from a bug, and the stop flag that
SIGINT / SIGTERM set during a run (docs/refdem.md, "Errors and exit codes").

Light on purpose (no numpy, no stressgrid): ``refdem check`` and ``refdem timestep`` fail fast.
"""

from __future__ import annotations

import signal
import sys


class RunError(RuntimeError):
    """A run stopped: a particle left the domain or a value became non-finite."""


class PeerError(RuntimeError):
    """Raised on the ranks whose own part succeeded when another rank's failed
    (:func:`refdem.parallel.agree`); the message is that rank's, naming it."""

    def __init__(self, message, user_error=True, kind=""):
        super().__init__(message)
        self.user_error = user_error
        self.kind = kind


class Interrupted(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM at the end of a chunk, after writing a checkpoint of
    its last finished step (raised on every rank at the same step)."""

    def __init__(self, signum, step, time, checkpoint):
        super().__init__(f"interrupted at step {step} (t = {time:.6g} s); checkpoint written to "
                         f"{checkpoint}")
        self.signum, self.step, self.time, self.checkpoint = signum, step, time, checkpoint


def on_all_ranks(exc):
    """Mark an exception as raised alike on every rank (rank 0 reports it; nobody aborts)."""
    exc.all_ranks = True
    return exc


def raised_on_all_ranks(exc) -> bool:
    return bool(getattr(exc, "all_ranks", False))


class DecompositionError(ValueError):
    """The blocks cannot be made wide enough for the particles (refdem.parallel raises it)."""


def is_user_error(exc) -> bool:
    """An error of the input, the files or the run (exit 1, ``refdem: error: ...``), not a bug
    (``refdem: internal error: ...``)."""
    from .config import ConfigError

    if isinstance(exc, PeerError):
        return exc.user_error
    if isinstance(exc, (ConfigError, RunError, DecompositionError, OSError, MemoryError)):
        return True
    sg_errors = sys.modules.get("stressgrid.errors")     # imported only if stressgrid is
    return sg_errors is not None and isinstance(exc, sg_errors.InputError)


def one_line(exc) -> str:
    """The first line of an exception's message (an OSError as ``file: reason``)."""
    if isinstance(exc, MemoryError):
        return f"out of memory ({exc or 'allocation failed'}), expected a case that fits"
    if isinstance(exc, OSError) and exc.strerror:
        where = exc.filename if exc.filename is not None else ""
        return f"{where}: {exc.strerror}" if where else exc.strerror
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def describe(exc) -> tuple:
    """(user error?, exception type name, one line) of an exception, to send between ranks."""
    if isinstance(exc, PeerError):
        return exc.user_error, exc.kind, str(exc)
    return is_user_error(exc), type(exc).__name__, one_line(exc)


# ---------------------------------------------------------------------- the stop flag
_STOP = {"signal": 0}


def stop_requested() -> int:
    """The signal number that asked this process to stop (0: none)."""
    return _STOP["signal"]


def _on_signal(signum, frame):
    if _STOP["signal"]:
        # a second signal: stop at once (atomic outputs in progress remove their temp files)
        raise KeyboardInterrupt
    _STOP["signal"] = signum


def install_stop_handlers():
    """SIGINT and SIGTERM set the stop flag (the run loop stops at the end of its chunk and
    writes a checkpoint); a second signal raises KeyboardInterrupt. Returns a function that
    puts the previous handlers back."""
    _STOP["signal"] = 0
    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}

    def restore():
        for s, h in old.items():
            signal.signal(s, h)
    return restore
