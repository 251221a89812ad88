"""Monte Carlo campaigns: the cross product of scenarios x strategies x seeds x parameter values on Dask.

A sweep file (TOML) names what to vary; ``nbtrack sweep SWEEP.toml`` (or :func:`sweep`) runs every
combination as an independent :func:`nbtrack.sim.run` on a Dask cluster and writes::

    OUT/runs/<run id>/        the run's results folder (metrics.json, CSVs, f1_over_time.csv, figures,
                              run.json: its completion record), plus row.json (its table row)
    OUT/results.csv           the tidy table: one row per run, its parameters, status, error and
                              every metric of metrics.json flattened (``f1_1e-07``, ``mpc_median_ms``)

Example sweep file::

    name = "small"
    scenarios = ["paper"]                 # "paper" or scenario TOML paths (relative to this file)
    strategies = ["paper", "lawnmower"]
    seeds = [1, 2, 3]                     # or a count: seeds = 3 means 1, 2, 3
    [set]                                 # applied to every run (dotted scenario fields)
    duration = 1800.0
    "control.formulation" = "fast"
    [vary]                                # each key adds a factor to the cross product
    "sampling.action_range" = [60.0, 90.0]
    [vary."puff.wind"]                    # a table of named values: for lists and tables (schedules)
    steady = [{t = 0.0, direction = 245.0}]
    veer = [{t = 0.0, direction = 245.0}, {t = 23400.0, direction = 305.0, speed = 5.0}]

A varied value that is a list or a table (a wind schedule) is best given in a table of named
values: the names are what the run ids and the table's column show. Unnamed list values are
numbered ``#1``, ``#2`` ... in the order given.

A run's id is readable and ends in a hash of its fully resolved scenario, so rerunning a campaign
skips exactly the runs whose results folder is complete (its ``run.json`` record checks out), and a changed setting makes
new runs. A failed run is recorded with its error (``status = "failed"``) and the campaign goes on;
it is retried on the next rerun.
"""

from __future__ import annotations

import hashlib
import logging
import json
import math
import re
import time
import tomllib
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Callable

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .errors import InputError
from .sim.results import level_tag

#: Name of the tidy table in a campaign folder.
TABLE = "results.csv"
#: Columns that describe every run; a table has the varied fields between ``seed`` and ``status``.
PARAM_COLUMNS = ("run_id", "scenario", "strategy", "seed", "status", "error", "folder")


#: Limits of a sweep (docs/robustness.md): seeds, values per varied field and runs in all.
MAX_SEEDS = 10_000
MAX_RUNS = 10_000


class SweepFile(BaseModel):
    """A validated sweep file (see the module docstring); strict types, sizes checked before use."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    name: str = Field(default="sweep", pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$",
                      description="campaign name (default output folder campaigns/NAME): letters, digits, "
                      "'.', '_', '-', not starting with '.'")
    scenarios: tuple[Annotated[str, Field(min_length=1, max_length=4096)], ...] = Field(
        default=("paper",), min_length=1, max_length=100, description='"paper" or scenario TOML files')
    strategies: tuple[str, ...] = Field(default=("paper",), min_length=1, max_length=100,
                                        description="sampling strategies")
    seeds: tuple[int, ...] | int = Field(default=(1,), description=f"seeds, or a count n meaning 1..n "
                                         f"(at most {MAX_SEEDS})")
    set: dict[str, Any] = Field(default_factory=dict, description="dotted scenario fields set in every run")
    vary: dict[str, tuple[Any, ...] | dict[str, Any]] = Field(
        default_factory=dict, description="dotted scenario field -> values to sweep, or a table of named values")

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if (v if isinstance(v, int) else len(v)) > MAX_SEEDS:
            raise ValueError(f"at most {MAX_SEEDS} seeds")
        seeds = tuple(range(1, v + 1)) if isinstance(v, int) else tuple(v)
        if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
            raise ValueError("a count >= 1 or a list of distinct seeds >= 0")
        return seeds

    @field_validator("set", "vary")
    @classmethod
    def _dotted_keys(cls, v):
        bad = [k for k in v if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*", k)]
        if bad:
            raise ValueError(f"dotted scenario field names like \"control.horizon\" (not {bad[:3]})")
        return v

    @field_validator("set")
    @classmethod
    def _one_value(cls, v):
        nested = [k for k, value in v.items() if isinstance(value, dict)]
        if nested:
            raise ValueError(f"one value per dotted field, not a table (write \"{nested[0]}.FIELD\" = value)")
        return v

    @field_validator("strategies")
    @classmethod
    def _strategies(cls, v):
        from .sampling import SAMPLERS

        unknown = [s for s in v if s not in SAMPLERS]
        if unknown:
            raise ValueError(f"strategies from {sorted(SAMPLERS)} (unknown: {unknown})")
        return v

    @field_validator("vary")
    @classmethod
    def _vary(cls, v):
        empty = [k for k, values in v.items() if not values]
        if empty:
            raise ValueError(f"at least one value per key (empty: {empty})")
        names = [n for values in v.values() if isinstance(values, dict) for n in values]
        bad = [n for n in names if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,23}", n)]
        if bad:
            raise ValueError(f"value names of letters, digits, '.', '_', '+', '-' (at most 24; not {bad[:3]})")
        return v

    def choices(self, key: str) -> tuple[list, list]:
        """The values of varied field ``key`` and the names that stand for them in run ids and the table:
        a table's names, scalars themselves, other lists numbered ``#1``, ``#2``..."""
        values = self.vary[key]
        if isinstance(values, dict):
            return list(values.values()), list(values)
        return list(values), [v if not isinstance(v, (list, tuple, dict)) else f"#{i + 1}" for i, v in enumerate(values)]

    @property
    def n_runs(self) -> int:
        """Runs of the cross product (without building it)."""
        n = len(self.scenarios) * len(self.strategies) * len(self.seeds)
        for values in self.vary.values():
            n *= len(values)
        return n


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: what to fly and where its results go."""

    run_id: str
    scenario: dict  #: the fully resolved scenario (JSON-able), validated
    params: dict  #: the row's parameter columns: scenario, strategy, seed and each varied field
    folder: str


# --- reading and planning -------------------------------------------------------------------
def load_sweep(path: str | Path) -> SweepFile:
    """Read and validate a sweep TOML file; problems raise :class:`InputError` naming the field."""
    from .config import as_tuples
    from .files import read_text

    path = Path(path)
    try:
        data = tomllib.loads(read_text(path, "sweep file", "a TOML file"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError("sweep file", str(path), f"valid TOML ({exc})") from None
    seeds = data.get("seeds")
    if isinstance(seeds, list) and len(seeds) > MAX_SEEDS:  # cheap checks first
        raise InputError("seeds", f"{len(seeds)} seeds", f"at most {MAX_SEEDS} seeds", str(path))
    data = {k: (v if k in ("set", "vary") else as_tuples(v)) for k, v in data.items()}
    if isinstance(data.get("vary"), dict):
        data["vary"] = {k: tuple(v) if isinstance(v, list) else v for k, v in data["vary"].items()}
    try:
        sweep = SweepFile.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        field = str(first["loc"][0]) if first["loc"] else "sweep"  # a top-level field (unions add type names)
        allowed = first["msg"].removeprefix("Value error, ")
        if first["type"] == "extra_forbidden":
            allowed = f"a known sweep field ({', '.join(SweepFile.model_fields)})"
        raise InputError(field, first.get("input"), allowed, str(path)) from None
    if sweep.n_runs > MAX_RUNS:
        raise InputError("sweep", f"{sweep.n_runs} runs", f"at most {MAX_RUNS} runs in one campaign", str(path))
    return sweep


def set_dotted(data: dict, dotted: str, value) -> None:
    """Set ``data["a"]["b"] = value`` for ``dotted = "a.b"`` (creating tables as needed)."""
    *parents, last = dotted.split(".")
    node = data
    for key in parents:
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise InputError(dotted, value, f"a field inside a table ({key} is not one)")
    node[last] = value


def _base_scenario(source: str, base_dir: Path) -> tuple[str, dict]:
    """A scenario's label and its data: ``"paper"`` or a TOML file relative to ``base_dir``."""
    from . import scenario as sc

    if source == "paper":
        return "paper", sc.paper_scenario().model_dump(mode="json")
    path = Path(source) if Path(source).is_absolute() else base_dir / source
    return path.stem, sc.load(path).model_dump(mode="json")


def _resolved(base: dict, strategy: str, seed: int, changes: dict, source: str) -> dict:
    """The base scenario with strategy, seed and dotted changes applied, validated; JSON-able."""
    from . import scenario as sc

    data = json.loads(json.dumps(base))
    for key, value in changes.items():
        set_dotted(data, key, value)
    data.setdefault("sampling", {})["strategy"] = strategy
    for v in data.get("vehicles", []):
        v.pop("strategy", None)  # the sweep's strategy applies to every vehicle
    data["seed"] = seed
    data.setdefault("output", {})["progress"] = False
    return sc.from_dict(data, source=source).model_dump(mode="json")


def _slug(value) -> str:
    """A short file-name-safe rendering of a parameter value."""
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", f"{value:g}" if isinstance(value, float) else str(value))[:24]


def run_id(label: str, strategy: str, seed: int, varied: dict, resolved: dict) -> str:
    """Readable id of a run, ending in a hash of its resolved scenario (so changed settings differ)."""
    digest = hashlib.sha256(json.dumps(resolved, sort_keys=True).encode()).hexdigest()[:8]
    parts = [label, strategy, f"seed{seed}"] + [f"{k.split('.')[-1]}{_slug(v)}" for k, v in varied.items()]
    return "-".join(_slug(p) for p in parts) + f"-{digest}"


def plan(sweep: SweepFile, out: Path, base_dir: Path = Path("."), source: str = "sweep") -> list[RunSpec]:
    """Every run of ``sweep`` (validated before anything runs), with its folder under ``out/runs``."""
    import itertools

    keys = list(sweep.vary)
    choices = [list(zip(*sweep.choices(k))) for k in keys]  # (value, name) pairs per key
    specs = []
    for src in sweep.scenarios:
        label, base = _base_scenario(src, base_dir)
        for strategy, seed, picked in itertools.product(sweep.strategies, sweep.seeds, itertools.product(*choices)):
            varied = {k: value for k, (value, _) in zip(keys, picked)}
            named = {k: name for k, (_, name) in zip(keys, picked)}
            resolved = _resolved(base, strategy, seed, {**sweep.set, **varied}, source)
            rid = run_id(label, strategy, seed, named, resolved)
            params = {"scenario": label, "strategy": strategy, "seed": seed, **named}
            specs.append(RunSpec(rid, resolved, params, str(out / "runs" / rid)))
    ids = [s.run_id for s in specs]
    if len(set(ids)) != len(ids):
        raise InputError("sweep", "duplicate runs", "distinct combinations (a value repeated in a list?)", source)
    return specs


# --- one run (executes on a Dask worker) ------------------------------------------------------
def flatten_metrics(metrics: dict) -> dict:
    """metrics.json as one flat row: per-level figures get a ``_<level>`` suffix (``f1_1e-07``),
    nested tables a prefix (``mpc_median_ms``); lists become ``; ``-joined text. None stays None."""
    row: dict[str, Any] = {}
    for key, value in metrics.items():
        if key == "levels":
            for lv in value:
                tag = level_tag(lv["level"])
                row.update({f"{k}_{tag}": v for k, v in lv.items() if k != "level"})
        elif isinstance(value, dict):
            row.update({f"{key}_{k}": v for k, v in value.items()})
        elif isinstance(value, (list, tuple)):
            row[key] = "; ".join(map(str, value))
        else:
            row[key] = value
    return row


def _row(spec: RunSpec, status: str, error: str = "", metrics: dict | None = None) -> dict:
    return {"run_id": spec.run_id, **spec.params, "status": status, "error": error, "folder": spec.folder,
            **flatten_metrics(metrics or {})}


#: A campaign's own record of one run (its table row), beside the run's results.
ROW = "row.json"


def execute(spec: RunSpec, plume: bytes | None = None) -> tuple[dict, bytes | None]:
    """Fly one run on a worker; returns its table row and its results folder packed (tar.gz bytes).

    Nothing is read from or written to a path the client knows: the run works in a private
    temporary folder, the plume file (if the scenario has one) arrives as ``plume`` bytes, and the
    results go back to the client, which unpacks them (:func:`unpack`). Never raises: a failure is
    a ``failed`` row (with the traceback as ``traceback``) and no folder.
    """
    import tempfile

    from . import scenario as sc
    from .plume import read_field
    from .sim import run

    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="nbtrack-run-") as tmp:
        try:
            scn = sc.from_dict(spec.scenario)
            field = None
            if plume is not None:
                src = Path(tmp) / ("plume" + Path(scn.plume).suffix)
                src.write_bytes(plume)
                field = read_field(src, **scn.plume_options.read_options())
            out = Path(tmp) / "run"
            run(scn, field, out=out, progress=False)
            row, blob = _row(spec, "ok", metrics=json.loads((out / "metrics.json").read_text())), pack(out)
        except Exception as exc:  # noqa: BLE001 -- a failed run is data, not the end of the campaign
            row, blob = _row(spec, "failed", f"{type(exc).__name__}: {exc}"), None
            row["traceback"] = traceback.format_exc()
    row["campaign_wall_s"] = time.perf_counter() - start
    return row, blob


def pack(folder: Path) -> bytes:
    """A results folder as tar.gz bytes (paths relative to it)."""
    import io
    import tarfile

    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz", compresslevel=1) as tar:
        for path in sorted(folder.rglob("*")):
            tar.add(path, arcname=str(path.relative_to(folder)), recursive=False)
    return buf.getvalue()


def unpack(blob: bytes, folder: Path) -> Path:
    """Write a packed results folder to ``folder`` (replacing an incomplete one) and check it."""
    import io
    import shutil
    import tarfile

    from .sim.folder import is_complete

    tmp = folder.with_name(folder.name + ".unpacking")
    shutil.rmtree(tmp, ignore_errors=True)
    with tarfile.open(fileobj=io.BytesIO(blob), mode="r:gz") as tar:
        tar.extractall(tmp, filter="data")
    if not is_complete(tmp):
        raise InputError("run results", str(folder), "a complete results folder (run.json and its files)")
    if folder.exists():
        shutil.rmtree(folder)
    tmp.rename(folder)
    return folder


def record(spec: RunSpec, row: dict, blob: bytes | None) -> dict:
    """On the client: put a finished run's results and its row (``row.json``; ``error.txt`` on failure)
    into its folder under the campaign; returns the row for the table."""
    from .sim.recorder import write_metrics

    folder = Path(spec.folder)
    trace = row.pop("traceback", "")
    if blob is not None:
        unpack(blob, folder)
    else:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "error.txt").write_text(trace or row.get("error", ""))
    write_metrics(folder / ROW, row)
    return row


def plume_bytes(spec: RunSpec) -> bytes | None:
    """The bytes of a run's plume file, read on the client (None for the embedded plume).

    Raises :class:`InputError` naming the file when it cannot be read."""
    from .files import MAX_FILE_BYTES

    source = spec.scenario.get("plume", "default")
    if source in ("default", "puff"):  # embedded models: nothing to send
        return None
    path = Path(source)
    try:
        size = path.stat().st_size
        if size > 50 * MAX_FILE_BYTES:
            raise InputError("plume", source, "a plume file of at most 500 MB to send to the workers")
        return path.read_bytes()
    except OSError as exc:
        raise InputError("plume", source, f"a readable plume file ({exc.strerror or exc})") from None


def cached_row(spec: RunSpec) -> dict | None:
    """The row of a run whose results folder is complete (its ``run.json`` record checks out), else None."""
    from .sim.folder import is_complete

    folder = Path(spec.folder)
    if not is_complete(folder):
        return None
    row = _row(spec, "ok", metrics=json.loads((folder / "metrics.json").read_text()))
    info = folder / ROW
    if info.is_file():
        row["campaign_wall_s"] = json.loads(info.read_text()).get("campaign_wall_s")
    return row


# --- the campaign ----------------------------------------------------------------------------
def _client(workers: int, scheduler: str | None):
    """A Dask client: to ``scheduler`` if given, else on a new local cluster of processes."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise InputError("dask", "not installed", "pip install -e '.[campaign]'") from None
    if scheduler:
        return Client(scheduler), None
    if workers < 1:
        raise InputError("--workers", workers, "an integer >= 1")
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.WARNING)
    return Client(cluster), cluster


def write_table(rows: list[dict], path: Path, params: list[str] = ()) -> Path:
    """The tidy table (CSV), rows in plan order; columns ``run_id``, the run parameters ``params``
    (scenario, strategy, seed, then each varied field), ``status, error, folder``, then the metrics."""
    import pandas as pd

    frame = pd.DataFrame(rows)
    first = [c for c in ("run_id", *params, *PARAM_COLUMNS) if c in frame.columns]
    first = list(dict.fromkeys(first))
    frame = frame[first + [c for c in frame.columns if c not in first]]
    path.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(path, index=False)
    return path


def sweep(specs: list[RunSpec], out: Path, *, workers: int = 1, scheduler: str | None = None,
          log: Callable[[str], None] = print) -> Path:
    """Run the runs of ``specs`` not already done on Dask; write ``out/results.csv``; its path.

    The table lists every planned run and is rewritten after each one finishes (runs not yet done
    have ``status = "pending"``), so an interrupted campaign still leaves a usable table.
    """
    rows = {s.run_id: cached_row(s) or _row(s, "pending") for s in specs}
    todo = [s for s in specs if rows[s.run_id]["status"] == "pending"]
    params = list(dict.fromkeys(k for s in specs for k in s.params))
    path = out / TABLE

    def save() -> None:
        write_table([rows[s.run_id] for s in specs], path, params)

    log(f"{len(specs)} runs: {len(specs) - len(todo)} already done, {len(todo)} to run")
    save()
    for spec, row in _run_on_dask(todo, workers, scheduler, log) if todo else ():
        rows[spec.run_id] = row
        save()
    return path


def _run_on_dask(todo: list[RunSpec], workers: int, scheduler: str | None, log):
    """Submit every spec with its plume's bytes; yield ``(spec, row)`` as runs finish and their
    results are unpacked on the client (a lost task, an unreadable plume: a failed row)."""
    client, cluster = _client(workers, scheduler)  # a clear InputError when Dask is missing
    from dask.distributed import as_completed

    try:
        futures, plumes, done = {}, {}, 0
        for spec in todo:
            try:
                source = spec.scenario.get("plume", "default")
                if source not in plumes:
                    data = plume_bytes(spec)
                    plumes[source] = None if data is None else client.scatter(data, broadcast=True)
            except InputError as exc:
                done += 1
                row = record(spec, _row(spec, "failed", f"InputError: {exc}"), None)
                log(f"[{done}/{len(todo)}] {spec.run_id}: failed ({row['error']})")
                yield spec, row
                continue
            futures[client.submit(execute, spec, plumes[source], key=f"nbtrack-{spec.run_id}", pure=False)] = spec
        for fut in as_completed(futures):
            spec = futures[fut]
            try:
                row = record(spec, *fut.result())
            except Exception as exc:  # noqa: BLE001 -- e.g. a worker died
                row = record(spec, _row(spec, "failed", f"{type(exc).__name__}: {exc}"), None)
            done += 1
            log(f"[{done}/{len(todo)}] {spec.run_id}: {row['status']}"
                + (f" ({row['error']})" if row["error"] else f" in {row.get('campaign_wall_s', math.nan):.0f} s"))
            yield spec, row
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
