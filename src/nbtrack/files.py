"""Reading small input files (scenarios, sweeps, STATE.json, tables) with one-line errors."""

from __future__ import annotations

from pathlib import Path

from .errors import InputError

#: Largest small input file read whole, bytes (docs/robustness.md).
MAX_FILE_BYTES = 10_000_000


def read_text(path: str | Path, what: str, kind: str, limit: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of a small input file; a missing, unreadable, huge or non-UTF-8 file is an
    :class:`InputError` naming it (``what``: the field, ``kind``: what it should be)."""
    path = Path(path)
    try:
        if path.stat().st_size > limit:
            raise InputError(what, str(path), f"{kind} of at most {limit // 1_000_000} MB")
        return path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise InputError(what, str(path), f"a readable {kind} ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise InputError(what, str(path), f"{kind} in UTF-8 (byte {exc.start} is not)") from None
