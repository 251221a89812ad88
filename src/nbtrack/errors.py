"""Errors that nbtrack raises for bad input.

Every input problem is an :class:`InputError` that names the field, the value and
what is allowed, so the CLI can print one clear line (exit status 2) instead of a
traceback from deep inside numpy or xarray.
"""

from __future__ import annotations


class NbtrackError(Exception):
    """Base class of all errors nbtrack raises on purpose."""


class InputError(NbtrackError, ValueError):
    """A user-supplied value is wrong.

    Parameters
    ----------
    field:
        Name of the offending field (e.g. ``"vehicles[1].start"`` or ``"units"``).
    value:
        The value that was given (shown with ``repr``); may be ``None``.
    allowed:
        What would have been accepted, in words (e.g. ``"> 0 m"``).
    source:
        Optional file or context the field came from.
    """

    def __init__(self, field: str, value: object, allowed: str, source: str | None = None):
        self.field = field
        self.value = value
        self.allowed = allowed
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field} = {shorten(repr(value))} is not allowed; expected {shorten(str(allowed), 400)}")

    def __reduce__(self):
        # rebuilt from its own fields, so an error raised in a worker process reaches the caller whole
        return (type(self), (self.field, self.value, self.allowed, self.source))


class OutputError(NbtrackError):
    """A result cannot be written: ``path`` and the reason (unwritable, full disk, ...)."""

    def __init__(self, path: str, reason: str):
        self.path, self.reason = path, reason
        super().__init__(f"cannot write {shorten(path, 300)}: {reason}")

    def __reduce__(self):
        return (type(self), (self.path, self.reason))


#: Longest value shown in an error line, characters (a 50 MB value is not echoed whole).
MAX_SHOWN = 120


def shorten(text: str, limit: int = MAX_SHOWN) -> str:
    """``text`` on one line, or its start and end around ``...`` with its length when longer than ``limit``."""
    text = " ".join(str(text).split()) if "\n" in str(text) or "\r" in str(text) else str(text)
    if len(text) <= limit:
        return text
    keep = max(limit - 30, 10)
    return f"{text[: keep // 2]}...{text[-(keep // 2):]} ({len(text)} characters)"


class SolverError(NbtrackError):
    """The MILP solver failed in a way the caller must handle."""
