"""Where a run writes: results folders that appear only when complete (docs/robustness.md).

A run into ``OUT`` works in the sibling ``OUT.partial/``: checkpoints, and the partial results of a
run stopped early (Ctrl-C, ``steps=``). When the run is complete its results are written there,
then ``run.json`` (the completion record: format, package version and the SHA-256 of every file),
and the folder is renamed to ``OUT`` in one step. So whenever a run is killed, there is either no
``OUT`` (perhaps an ``OUT.partial`` with a resumable checkpoint) or a complete ``OUT``, never a
folder that looks complete and is not. :func:`is_complete` checks a folder against its record.

``OUT`` that exists and is not empty is refused unless the caller forces (``--force``: the old
folder, and any ``OUT.partial``, is removed first) or resumes (``--resume OUT``). A stale
``OUT.partial`` (an unfinished run) is refused too: resume it or force. Before anything runs, the
folder is created and written to once and the free space is compared with an estimate of the
results' size, so an unwritable or full disk is an error before the run, not after it.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

from ..errors import InputError, OutputError
from ..version import __version__

RECORD = "run.json"
FORMAT = "nbtrack-run"
PARTIAL_SUFFIX = ".partial"


def work_folder(out: Path) -> Path:
    """The sibling folder a run into ``out`` works in: ``OUT.partial``."""
    out = Path(out)
    return out.with_name(out.name + PARTIAL_SUFFIX)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def is_complete(folder: Path) -> bool:
    """True when ``folder`` holds a completion record whose every file exists with its recorded hash."""
    folder = Path(folder)
    try:
        record = json.loads((folder / RECORD).read_text(encoding="utf-8"))
        files = record["files"] if record.get("format") == FORMAT else None
        return isinstance(files, dict) and bool(files) and all(
            _sha256(folder / name) == digest for name, digest in files.items())
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False


def prepare(out: Path, force: bool = False, estimate_bytes: int = 0) -> Path:
    """Check that a new run may write into ``out``; create and return its work folder.

    Raises :class:`InputError` for an ``out`` that is a file, a non-empty folder or has an
    unfinished ``OUT.partial`` (unless ``force``), and :class:`OutputError` when the folder cannot
    be written or the disk lacks ``estimate_bytes``.
    """
    out, work = Path(out), work_folder(out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "a folder (this is a file)")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise InputError("--out", str(out), "a new or empty folder (--force replaces it whole, --resume continues it)")
    if work.exists() and not force:
        raise InputError("--out", str(out), f"a folder without an unfinished run ({work.name} holds one: "
                                             "--resume continues it, --force starts over)")
    if force:
        for stale in (out, work):
            if stale.is_dir():
                shutil.rmtree(stale)
            elif stale.exists():
                stale.unlink()
    return _writable(work, estimate_bytes)


def reopen(out: Path) -> Path:
    """The work folder of an unfinished run into ``out`` (``--resume OUT``)."""
    out, work = Path(out), work_folder(out)
    if is_complete(out):
        raise InputError("--resume", str(out), "an unfinished run (this one is complete; nothing to resume)")
    if not work.is_dir():
        raise InputError("--resume", str(out), f"a run that was stopped (no {work.name}/ with a checkpoint)")
    return _writable(work, 0)


def _writable(work: Path, estimate_bytes: int) -> Path:
    """Create ``work``, write a probe file, compare free space with ``estimate_bytes``."""
    try:
        work.mkdir(parents=True, exist_ok=True)
        probe = work / ".write-test"
        probe.write_bytes(b"ok")
        probe.unlink()
        free = shutil.disk_usage(work).free
    except OSError as exc:
        raise OutputError(str(exc.filename or work), exc.strerror or str(exc)) from None
    if free < estimate_bytes:
        raise OutputError(str(work), f"{free / 1e6:.0f} MB free, the results need about {estimate_bytes / 1e6:.0f} MB")
    return work


def complete(work: Path, out: Path, keep: tuple[str, ...] = ()) -> Path:
    """Seal ``work`` (record with the hashes of its files, fsync) and rename it to ``out``.

    Checkpoint files are removed first unless named in ``keep``.
    """
    work, out = Path(work), Path(out)
    for name in ("checkpoint.npz", "checkpoint.npz.tmp"):
        if name not in keep:
            (work / name).unlink(missing_ok=True)
    files = sorted(p for p in work.rglob("*") if p.is_file() and p.name != RECORD)
    record = {"format": FORMAT, "nbtrack": __version__,
              "files": {str(p.relative_to(work)): _sha256(p) for p in files}}
    with open(work / RECORD, "w", encoding="utf-8") as fh:
        json.dump(record, fh, indent=1)
        fh.flush()
        os.fsync(fh.fileno())
    if out.is_dir() and not any(out.iterdir()):
        out.rmdir()  # an empty folder the user made for the results
    os.replace(work, out)
    return out
