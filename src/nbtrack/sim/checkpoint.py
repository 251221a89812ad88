"""Checkpoints of a running mission: a documented, pickle-free file written atomically.

This module only serialises, hashes and checks. What is saved is the mission's
``state_dict()``, composed of each part's own (``Vehicle``, ``ProbabilisticMap``, ``Exchange``,
the controllers, ``Recorder``), so a new field in a part needs no edit here.

Format (version 2)
    One NPZ file, ``checkpoint.npz`` in the results folder: a zip of ``.npy`` arrays (numeric
    dtypes only; read with ``numpy.load(path, allow_pickle=False)``). The entry ``__meta__`` is a
    ``uint8`` array holding UTF-8 JSON with

    - ``format`` = ``"nbtrack-checkpoint"``, ``version`` = 2, ``nbtrack`` (package version);
    - ``scenario``: the full scenario as TOML (as ``config.toml``); ``field_sha256``: fingerprint
      of the plume field (grid and values) the run flies in;
    - ``state``: the mission's state dict, every numpy array in it replaced by
      ``{"__array__": NAME}``, NAME the array entry holding it (its path in the dict, dotted);
    - ``arrays``: SHA-256 of every array entry (dtype, shape and bytes);
    - ``meta_sha256``: SHA-256 of the canonical JSON of all of the above, so an edited value
      (step index, levels, alive flags, wall time, stored scenario, ...) is refused too.

Writing goes to ``checkpoint.npz.tmp`` in the same folder, is flushed to disk, then renamed over
the old checkpoint (``os.replace``), so a run killed at any moment (SIGKILL included) leaves the
previous or the new checkpoint, never a torn one. Loading checks the format, version and every
hash; restoring checks the field's fingerprint and that the state fits the scenario; any problem
is an :class:`~nbtrack.errors.InputError` naming it.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from ..version import __version__
from ..errors import InputError
from ..scenario import dumps

FORMAT = "nbtrack-checkpoint"
VERSION = 2
FILENAME = "checkpoint.npz"
_ARRAY = "__array__"


def field_fingerprint(fld) -> str:
    """SHA-256 over a field's grid and values (a dynamic field's own ``fingerprint()``: its
    grid, times and frames, or its model's parameters): a resumed run must fly in the same field."""
    own = getattr(fld, "fingerprint", None)
    if own is not None:
        return own()
    g = fld.grid
    h = hashlib.sha256(repr((g.x0, g.y0, g.dx, g.nx, g.ny)).encode())
    h.update(np.ascontiguousarray(fld.values, dtype=float).tobytes())
    return h.hexdigest()


def _digest(a: np.ndarray) -> str:
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _canonical(meta: dict) -> bytes:
    return json.dumps(meta, sort_keys=True, separators=(",", ":"), default=_plain).encode("utf-8")


def _plain(obj):
    """JSON for numpy scalars; anything else that is not JSON is a bug in a state_dict."""
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    raise TypeError(f"a state_dict holds {type(obj).__name__}, which a checkpoint cannot store")


# --- nested state <-> JSON + arrays -----------------------------------------------------------
def flatten(state, arrays: dict[str, np.ndarray], path: str = "state"):
    """``state`` with every array moved into ``arrays`` (by dotted path) and replaced by a reference."""
    if isinstance(state, np.ndarray):
        arrays[path] = state
        return {_ARRAY: path}
    if isinstance(state, dict):
        return {str(k): flatten(v, arrays, f"{path}.{k}") for k, v in state.items()}
    if isinstance(state, (list, tuple)):
        return [flatten(v, arrays, f"{path}.{i}") for i, v in enumerate(state)]
    return state


def unflatten(tree, arrays: dict[str, np.ndarray]):
    """The inverse of :func:`flatten`."""
    if isinstance(tree, dict):
        if set(tree) == {_ARRAY}:
            return arrays[tree[_ARRAY]]
        return {k: unflatten(v, arrays) for k, v in tree.items()}
    if isinstance(tree, list):
        return [unflatten(v, arrays) for v in tree]
    return tree


# --- the file -------------------------------------------------------------------------------------
def capture(mission) -> tuple[dict, dict[str, np.ndarray]]:
    """The metadata (without hashes) and the array entries of ``mission``'s checkpoint."""
    arrays: dict[str, np.ndarray] = {}
    tree = flatten(mission.state_dict(), arrays)
    meta = {"format": FORMAT, "version": VERSION, "nbtrack": __version__, "scenario": dumps(mission.scenario),
            "field_sha256": mission.field_sha256, "state": tree}
    return meta, {k: np.asarray(v) for k, v in arrays.items()}


def save(path: Path, mission) -> int:
    """Write ``mission``'s checkpoint atomically (temp file, fsync, rename); returns its size in bytes."""
    meta, arrays = capture(mission)
    return write(path, meta, arrays)


def write(path: Path, meta: dict, arrays: dict[str, np.ndarray]) -> int:
    """Hash ``meta`` and ``arrays`` and write them atomically to ``path``; returns the size in bytes."""
    path = Path(path)
    meta = {k: v for k, v in meta.items() if k not in ("arrays", "meta_sha256")}
    meta["arrays"] = {k: _digest(v) for k, v in arrays.items()}
    meta["meta_sha256"] = hashlib.sha256(_canonical(meta)).hexdigest()
    blob = np.frombuffer(_canonical(meta), dtype=np.uint8)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, __meta__=blob, **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path.stat().st_size


def load(path: Path) -> tuple[dict, dict]:
    """Read and check a checkpoint: (meta, the mission's state dict). A bad file raises InputError naming it."""
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise InputError("checkpoint", src, f"an existing {FILENAME} written by nbtrack run")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(bytes(data.pop("__meta__")).decode("utf-8"))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as exc:
        raise InputError("checkpoint", src, f"an nbtrack checkpoint (NPZ with a JSON __meta__ entry; "
                                            f"{type(exc).__name__}: {exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise InputError("checkpoint format", meta.get("format") if isinstance(meta, dict) else None,
                         f"{FORMAT!r} (this is not an nbtrack checkpoint)", src)
    if meta.get("version") != VERSION:
        raise InputError("checkpoint version", meta.get("version"), f"{VERSION} (written by this nbtrack)", src)
    stated = meta.pop("meta_sha256", None)
    if stated != hashlib.sha256(_canonical(meta)).hexdigest():
        raise InputError("checkpoint metadata", "hash mismatch",
                         "an unmodified checkpoint (its step index, levels, alive flags, wall time, scenario, ... "
                         "are covered by meta_sha256)", src)
    digests = meta.get("arrays")
    if not isinstance(digests, dict) or set(digests) != set(data):
        raise InputError("checkpoint arrays", sorted(data), "the arrays its metadata lists", src)
    for name, arr in data.items():
        if _digest(arr) != digests[name]:
            raise InputError(f"checkpoint array {name}", "hash mismatch", "an unmodified checkpoint", src)
    if not isinstance(meta.get("scenario"), str) or not isinstance(meta.get("state"), dict):
        raise InputError("checkpoint", src, "a checkpoint with a scenario and a state")
    return meta, unflatten(meta["state"], data)


def restore(mission, meta: dict, state: dict, source: str | None = None) -> None:
    """Put ``mission`` (freshly built from the checkpoint's scenario and field) into the saved state."""
    if meta.get("field_sha256") != mission.field_sha256:
        raise InputError("plume", mission.scenario.plume, "the field this checkpoint was written with "
                         "(same grid and values; pass it with --plume)", source)
    try:
        mission.load_state(state)
    except InputError:
        raise
    except (KeyError, IndexError, ValueError, TypeError, AttributeError) as exc:
        raise InputError("checkpoint", source, f"a complete checkpoint of this scenario "
                                               f"({type(exc).__name__}: {exc})") from None
