"""How many threads stressgrid's compiled kernels use.

The default is numba's: every core, or ``NUMBA_NUM_THREADS`` when it is set. Results do not
depend on the number of threads (bitwise): each cell's sums are made by one thread, in contact
order. ``set_threads(n)`` changes it for the process; ``with threads(n):`` for a block; the
command line takes ``stressgrid --threads N``.

Examples
--------
>>> import stressgrid as sg
>>> snap = sg.examples.random_assembly(200, seed=3)
>>> with sg.threads(1):
...     one = sg.grid_stress(snap, "bagi", (3, 3, 3)).sigma
>>> bool((one == sg.grid_stress(snap, "bagi", (3, 3, 3)).sigma).all())
True
"""

from __future__ import annotations

import contextlib

import numba

from .errors import InputError

__all__ = ["set_threads", "get_threads", "threads"]


def get_threads() -> int:
    """The number of threads the kernels use now."""
    return int(numba.get_num_threads())


def set_threads(n) -> int:
    """Use ``n`` threads (1 to ``NUMBA_NUM_THREADS``, numba's limit for the process); returns
    the number used before."""
    limit = int(numba.config.NUMBA_NUM_THREADS)
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= limit:
        raise InputError(f"threads: got {n!r}, expected a whole number from 1 to {limit} "
                         f"(NUMBA_NUM_THREADS, default: the number of cores)")
    before = get_threads()
    numba.set_num_threads(n)
    return before


@contextlib.contextmanager
def threads(n):
    """Use ``n`` threads inside a ``with`` block."""
    before = set_threads(n)
    try:
        yield n
    finally:
        numba.set_num_threads(before)
