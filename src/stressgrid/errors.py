"""Exceptions raised by stressgrid.

Every error a user can cause is an :class:`InputError` (a :class:`ValueError`) whose message is
one line naming what is wrong, where, and what was expected.
"""

from __future__ import annotations


class StressgridError(Exception):
    """Base class of stressgrid's own errors."""


#: temporary files standing for a user's file (a decompressed dump): the name said in messages
DISPLAY_NAMES = {}


def display_name(path) -> str:
    """The name of ``path`` to show a user (the compressed file for its decompressed copy)."""
    return DISPLAY_NAMES.get(str(path), str(path))


class InputError(StressgridError, ValueError):
    """Input data (a table, a file, an argument) is not what stressgrid expects."""

    def __str__(self):
        text = super().__str__()
        for tmp, shown in DISPLAY_NAMES.items():
            if tmp in text:
                text = text.replace(tmp, shown)
        return text


class ReadError(InputError):
    """A file could not be read; names the file and, where known, the line and column."""

    def __init__(self, path, message, line=None, column=None, expected=None):
        self.path = display_name(path)
        self.line = line
        self.column = column
        self.expected = expected
        where = self.path
        if line is not None:
            where += f", line {line}"
        if column is not None:
            where += f", column {column}"
        text = f"{where}: {message}"
        if expected:
            text += f" (expected {expected})"
        super().__init__(text)


class UnknownFormatError(InputError):
    """The format of a file could not be determined, or the name given is not known."""


class ArgumentTypeError(InputError, TypeError):
    """An argument of a stressgrid function has the wrong type (a string where a Snapshot is
    expected, ``None``, a boolean in a grid shape); both an InputError and a TypeError."""
