"""Checkpoints of a running mission: a documented, pickle-free file written atomically.

Format (version 1)
    One NPZ file, ``checkpoint.npz`` in the results folder: a zip of ``.npy`` arrays (numeric
    dtypes only; read with ``numpy.load(path, allow_pickle=False)``). The entry ``__meta__`` is a
    ``uint8`` array holding UTF-8 JSON with

    - ``format`` = ``"nbtrack-checkpoint"``, ``version`` = 1, ``nbtrack`` (package version);
    - ``scenario``: the full scenario as TOML (as ``config.toml``); ``field_sha256``: fingerprint
      of the plume field (grid and values) the run flies in;
    - ``k`` (steps done), ``wall_s`` (wall time spent so far), ``alive``, ``levels``;
    - ``rng``: the bit-generator states (``numpy`` ``bit_generator.state`` dicts) of every
      vehicle's noise and sampler generator and of the fault generator;
    - ``points``: each vehicle's sampling point and dwell start; ``controllers``: each MPC's plan
      age; ``samplers``: each sampler's ``state_dict()`` (None for stateless samplers);
    - ``recorder``: fallback count and log, fault events, communication counts, steps recorded;
    - ``warnings``; ``arrays``: SHA-256 of every array entry (dtype, shape and bytes).

    Array entries: ``state`` (n, 4) vehicle states; ``exchange_seen`` (n, n) exchange progress;
    ``map<v>_<column>`` each map's sample columns (id, vehicle, t, x, y, z, iy, ix) in insertion
    order; ``plan<v>`` (N, 2) a controller's previous plan (absent: none); ``rec_<name>`` the
    recorder's rows so far (trajectory, per-step pair metrics, solve times, samples (m, 7)).

Writing goes to ``checkpoint.npz.tmp`` in the same folder, is flushed to disk, then renamed over
the old checkpoint (``os.replace``), so a run killed at any moment (SIGKILL included) leaves the
previous or the new checkpoint, never a torn one. Loading checks the format, version, hashes and
shapes; anything else is an :class:`~nbtrack.errors.InputError`.

Solver warm starts (HiGHS bases, the fast formulation's relaxations) are not saved: instead every
controller's solvers are reset at each periodic checkpoint, in the uninterrupted run too, so a
resumed run is identical to one that was never stopped.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import InputError
from ..mapping.map import ROW_DTYPE
from ..scenario import dumps

FORMAT = "nbtrack-checkpoint"
VERSION = 1
FILENAME = "checkpoint.npz"


def field_fingerprint(fld) -> str:
    """SHA-256 over a field's grid and values: a resumed run must fly in the same field."""
    g = fld.grid
    h = hashlib.sha256(repr((g.x0, g.y0, g.dx, g.nx, g.ny)).encode())
    h.update(np.ascontiguousarray(fld.values, dtype=float).tobytes())
    return h.hexdigest()


def _digest(a: np.ndarray) -> str:
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


# --- the file -------------------------------------------------------------------------
def save(path: Path, meta: dict, arrays: dict[str, np.ndarray]) -> int:
    """Write a checkpoint atomically (temp file, fsync, rename); returns its size in bytes."""
    path = Path(path)
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    meta = {**meta, "format": FORMAT, "version": VERSION, "arrays": {k: _digest(v) for k, v in arrays.items()}}
    blob = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, __meta__=blob, **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path.stat().st_size


def load(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """Read and check a checkpoint: (meta, arrays). A bad file raises InputError naming it."""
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
        raise InputError("checkpoint version", meta.get("version"), f"{VERSION}", src)
    digests = meta.get("arrays")
    if not isinstance(digests, dict) or set(digests) != set(data):
        raise InputError("checkpoint arrays", sorted(data), "the arrays its metadata lists", src)
    for name, arr in data.items():
        if _digest(arr) != digests[name]:
            raise InputError(f"checkpoint array {name}", "hash mismatch", "an unmodified checkpoint", src)
    return meta, data


# --- a mission's state ------------------------------------------------------------------
def capture(mission) -> tuple[dict, dict[str, np.ndarray]]:
    """Everything :func:`restore` needs to continue ``mission`` (a :class:`~nbtrack.sim.Mission`)."""
    m = mission
    ctrl = [m.mpc.controller(v).state_dict() for v in range(m.n)]
    meta = {
        "nbtrack": __version__, "scenario": dumps(m.scenario), "field_sha256": m.field_sha256,
        "k": int(m.k), "wall_s": float(m.wall_s), "alive": m.alive.tolist(), "levels": m.levels.tolist(),
        "rng": {"noise": [g.bit_generator.state for g in m.noise_rng],
                "sampler": [g.bit_generator.state for g in m.sampler_rng],
                "faults": m.fault_rng.bit_generator.state},
        "points": [p.state_dict() for p in m.points],
        "controllers": [{"age": c["age"]} for c in ctrl],
        "samplers": [s.state_dict() if hasattr(s, "state_dict") else None for s in m.samplers],
        "recorder": m.record.state_meta(), "warnings": list(m.warnings),
    }
    arrays = {"state": m.state.copy(), "exchange_seen": m.exchange.seen}
    for v, c in enumerate(ctrl):
        if c["plan"] is not None:
            arrays[f"plan{v}"] = c["plan"]
    for v, mp in enumerate(m.maps):
        rows = mp.export_rows()
        arrays.update({f"map{v}_{name}": rows[name] for name in ROW_DTYPE.names})
    arrays.update({f"rec_{k}": a for k, a in m.record.state_arrays().items()})
    return meta, arrays


def restore(mission, meta: dict, arrays: dict[str, np.ndarray], source: str | None = None) -> None:
    """Put ``mission`` (freshly built from the checkpoint's scenario and field) into the saved state."""
    if meta.get("field_sha256") != mission.field_sha256:
        raise InputError("plume", mission.scenario.plume, "the field this checkpoint was written with "
                         "(same grid and values; pass it with --plume)", source)
    try:
        _restore(mission, meta, arrays)
    except (KeyError, IndexError, ValueError, TypeError, AttributeError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError("checkpoint", source, f"a complete checkpoint of this scenario "
                                               f"({type(exc).__name__}: {exc})") from None


def _restore(m, meta: dict, arrays: dict[str, np.ndarray]) -> None:
    n = m.n
    state = np.asarray(arrays["state"], dtype=float)
    if state.shape != (n, 4) or len(meta["alive"]) != n or len(meta["levels"]) != n:
        raise ValueError(f"state for {n} vehicles expected")
    m.k, m.wall_s = int(meta["k"]), float(meta["wall_s"])
    m.state = state.copy()
    m.alive = np.array(meta["alive"], dtype=bool)
    m.levels = np.array(meta["levels"], dtype=float)
    for g, st in zip(m.noise_rng, meta["rng"]["noise"], strict=True):
        g.bit_generator.state = st
    for g, st in zip(m.sampler_rng, meta["rng"]["sampler"], strict=True):
        g.bit_generator.state = st
    m.fault_rng.bit_generator.state = meta["rng"]["faults"]
    for p, st in zip(m.points, meta["points"], strict=True):
        p.load_state(st)
    for v, c in enumerate(meta["controllers"]):
        plan = arrays.get(f"plan{v}")
        m.mpc.controller(v).load_state({"plan": plan, "age": c["age"]})
    for s, st in zip(m.samplers, meta["samplers"], strict=True):
        if st is not None:
            s.load_state(st)
    for v, mp in enumerate(m.maps):
        _restore_map(mp, v, arrays)
    m.exchange.load_seen(arrays["exchange_seen"])
    rec_arrays = {k[4:]: a for k, a in arrays.items() if k.startswith("rec_")}
    m.record.load_state(rec_arrays, meta["recorder"])
    m.warnings = list(meta["warnings"])


def _restore_map(mp, v: int, arrays: dict[str, np.ndarray]) -> None:
    """Re-insert map ``v``'s saved rows in their order, after checking they fit its grid."""
    cols = {name: arrays[f"map{v}_{name}"] for name in ROW_DTYPE.names}
    k = len(cols["id"])
    rows = np.empty(k, dtype=ROW_DTYPE)
    for name, col in cols.items():
        rows[name] = col
    g = mp.grid
    if k and ((rows["iy"] < 0).any() or (rows["iy"] >= g.ny).any() or (rows["ix"] < 0).any()
              or (rows["ix"] >= g.nx).any() or not np.isfinite(rows["z"]).all()):
        raise ValueError(f"map {v} has samples off its grid or non-finite values")
    if len(mp) != 0 or mp.import_rows(rows) != k:
        raise ValueError(f"map {v}: duplicate sample ids")
