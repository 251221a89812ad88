"""A vehicle's probabilistic map: a set of samples in a spatial index (III-A, SPEC decision 2).

The map never allocates per cell of the work area: it keeps the samples (records with a team-wide
unique id) in growing column arrays plus a hash of coarse buckets, and computes cell statistics
only for the window a query needs (:meth:`ProbabilisticMap.stats`). Memory therefore grows with
the samples taken, not with the area (a 100 km x 100 km grid at 10 m costs nothing until sampled).

Knowledge is a set of samples, so merging two maps is the union of their ids: commutative,
associative and idempotent, and no sample is counted twice (SPEC decision 2).

A map in the plume's frame (issue 16, :mod:`nbtrack.mapping.frame`) keeps the same samples, each
with the wind measured when it was taken, and answers queries from their re-projection to the
wind of its newest sample (rounded to the frame's lattice; re-projected only when that changes):
a function of the set of samples, so merging stays a union.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..grid import Grid
from .frame import PlumeFrame, StabilityHistory
from .estimate import (PAPER_D_IMP_M, PAPER_R_I, CellStats, Estimator, ImpactAreaEstimator, SampleView, Window,
                       age_weight, cell_index, half_width_cells, literal_kernel)

#: Bits of a sample id below the vehicle number: id = vehicle * 2**ID_BITS + own sequence number.
ID_BITS = 40

#: One stored sample: its record plus its cell (derived from x, y on the map's grid) and the wind
#: measured with it (direction deg from, speed m/s, stability class index 0 = A; NaN where not measured:
#: maps in the ground frame).
ROW_DTYPE = np.dtype([("id", np.int64), ("vehicle", np.int32), ("t", float), ("x", float), ("y", float),
                      ("z", float), ("iy", np.int64), ("ix", np.int64), ("wind_dir", float), ("wind_speed", float),
                      ("wind_class", float)])
#: Columns an older checkpoint may lack (filled with NaN: no wind measured).
_OPTIONAL_COLUMNS = ("wind_dir", "wind_speed", "wind_class")


def sample_id(vehicle: int, seq: int) -> int:
    """Team-wide unique id of the ``seq``-th sample taken by ``vehicle``."""
    return (int(vehicle) << ID_BITS) | int(seq)


@dataclass(frozen=True)
class Sample:
    """One measurement: ``z`` is the measured log10 concentration (kg m-3) at ``(x, y)`` m, time ``t`` s;
    ``wind_dir`` (deg, from), ``wind_speed`` (m/s) and ``wind_class`` (stability class index, 0 = A)
    the wind measured with it (NaN: none)."""

    id: int
    vehicle: int
    t: float
    x: float
    y: float
    z: float
    wind_dir: float = math.nan
    wind_speed: float = math.nan
    wind_class: float = math.nan


class ProbabilisticMap:
    """One vehicle's map of log10 concentration over ``grid`` (paper III-A).

    Parameters
    ----------
    grid:
        The work area and its cells (10 m in the paper).
    vehicle:
        Owner's vehicle number; ids of the samples it records are ``sample_id(vehicle, k)``.
    sigma2:
        Measurement-noise variance in (log10 units)^2 (paper: 1e-4; SPEC decision 1).
    floor:
        Concentration floor in kg m-3; the prior mean is ``log10(floor)`` with variance infinity.
    estimator:
        Default :class:`~nbtrack.mapping.estimate.Estimator` for :meth:`stats`; the paper's
        literal impact area (d_imp = 90 m, r_I = 0.1) if omitted.
    bucket_cells:
        Edge of a spatial-index bucket in cells.
    process_noise:
        ``q``, (log10 units)^2 per s: each cell's log10 concentration is a random walk, so a
        sample of age ``a`` counts with variance ``sigma2 + q a`` (issue 16, maps that forget;
        :func:`~nbtrack.mapping.estimate.age_weight`). 0 (the default) is the paper's static map.
    frame:
        A :class:`~nbtrack.mapping.frame.PlumeFrame`: queries see the samples re-projected to
        the wind of the newest sample (every sample must then carry its wind); None (the
        default): the ground frame, the samples where they were taken.
    """

    def __init__(self, grid: Grid, vehicle: int = 0, *, sigma2: float = 1e-4, floor: float = 1e-12,
                 estimator: Estimator | None = None, bucket_cells: int = 32, process_noise: float = 0.0,
                 frame: PlumeFrame | None = None):
        if not (math.isfinite(sigma2) and sigma2 > 0):
            raise InputError("sigma2", sigma2, "a finite noise variance > 0 (log10 units)^2")
        if not (math.isfinite(floor) and floor > 0):
            raise InputError("floor", floor, "a finite concentration > 0 kg m-3")
        if not (math.isfinite(process_noise) and process_noise >= 0):
            raise InputError("process_noise", process_noise, "a finite variance rate >= 0 (log10 units)^2 / s")
        if int(bucket_cells) != bucket_cells or bucket_cells < 1:
            raise InputError("bucket_cells", bucket_cells, "an integer >= 1")
        if not 0 <= int(vehicle) < 2 ** (62 - ID_BITS):
            raise InputError("vehicle", vehicle, f"an integer in [0, {2 ** (62 - ID_BITS)})")
        self.grid = grid
        self.vehicle = int(vehicle)
        self.sigma2 = float(sigma2)
        self.floor = float(floor)
        self.prior_mean = math.log10(floor)
        self.process_noise = float(process_noise)
        self._t_max = -math.inf  # newest sample time in the map, s: "now" for the age weights
        self.frame = frame
        self._newest_row = -1  # row of the newest sample (largest t, then id): its wind is the reference
        self._projection: _Projection | None = None
        self._history: StabilityHistory | None = None  # the class over time, from the samples (plume frame)
        self.estimator = estimator if estimator is not None else ImpactAreaEstimator(
            literal_kernel(half_width_cells(PAPER_D_IMP_M, grid.dx), PAPER_R_I))
        self._bucket = int(bucket_cells)
        self._rows = np.empty(16, dtype=ROW_DTYPE)
        self._n = 0
        self._row_of: dict[int, int] = {}
        self._buckets: dict[tuple[int, int], list[int]] = {}
        self._newest: dict[int, int] = {}  # vehicle -> row of its latest sample (largest t, then id)
        self._own_seq = 0

    # --- size and contents ---------------------------------------------------------------
    def __len__(self) -> int:
        return self._n

    def __contains__(self, sid: int) -> bool:
        return int(sid) in self._row_of

    @property
    def ids(self) -> frozenset[int]:
        """The ids of all samples the map holds."""
        return frozenset(self._row_of)

    def column(self, name: str) -> np.ndarray:
        """A read-only view of one column (``id, vehicle, t, x, y, z, iy, ix``) in insertion order."""
        view = self._rows[name][: self._n]
        view.flags.writeable = False
        return view

    def samples(self) -> SampleView:
        """All samples, sorted by id."""
        return self._view(np.arange(self._n))

    def sample_records(self) -> list[Sample]:
        """All samples as :class:`Sample` records, sorted by id."""
        r = self._rows[: self._n][np.argsort(self._rows["id"][: self._n], kind="stable")]
        return [Sample(int(i), int(ve), float(t), float(x), float(y), float(z), float(wd), float(ws), float(wc))
                for i, ve, t, x, y, z, wd, ws, wc in zip(*(r[name] for name in ("id", "vehicle", "t", "x", "y", "z",
                                                                               "wind_dir", "wind_speed", "wind_class")))]

    # --- adding ------------------------------------------------------------------------------
    def record(self, t: float, x: float, y: float, z: float, wind: tuple[float, ...] | None = None) -> int:
        """Add the owner's own new measurement (log10 value ``z`` at ``(x, y)`` m, time ``t`` s, in the
        measured ``wind`` (direction deg from, speed m/s[, stability class index]), if any); its id."""
        while sample_id(self.vehicle, self._own_seq) in self._row_of:
            self._own_seq += 1
        sid = sample_id(self.vehicle, self._own_seq)
        self._own_seq += 1
        wd, ws, wc = (tuple(wind) + (math.nan,))[:3] if wind is not None else (math.nan, math.nan, math.nan)
        self.add(Sample(sid, self.vehicle, t, x, y, z, float(wd), float(ws), float(wc)))
        return sid

    def add(self, sample: Sample) -> bool:
        """Add one sample; False (and nothing changes) if its id is already known."""
        if int(sample.id) in self._row_of:
            return False
        g = self.grid
        if not (g.xmin <= sample.x <= g.xmax and g.ymin <= sample.y <= g.ymax):
            raise InputError("sample.(x, y)", (sample.x, sample.y), f"a point inside the work area {self.grid.extent}")
        if not math.isfinite(sample.z):
            raise InputError("sample.z", sample.z, "a finite log10 concentration")
        row = np.array([(sample.id, sample.vehicle, sample.t, sample.x, sample.y, sample.z,
                         *cell_index(self.grid, sample.x, sample.y), sample.wind_dir, sample.wind_speed,
                         sample.wind_class)], dtype=ROW_DTYPE)
        self._check_wind(row)
        self._append(row)
        return True

    def absorb(self, other: "ProbabilisticMap", start: int = 0, stop: int | None = None) -> int:
        """Add the samples of ``other`` in its insertion rows ``[start, stop)`` that this map lacks.

        Cost is proportional to ``stop - start``; returns how many were new. Both maps must share
        the grid.
        """
        if other.grid != self.grid:
            raise InputError("other.grid", other.grid, f"the same grid as this map ({self.grid})")
        return self.import_rows(other.export_rows(start, stop))

    def export_rows(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """A copy of insertion rows ``[start, stop)`` as a :data:`ROW_DTYPE` array."""
        stop = self._n if stop is None else min(stop, self._n)
        start = min(max(start, 0), stop)
        return self._rows[start:stop].copy()

    def import_rows(self, rows: np.ndarray) -> int:
        """Add :data:`ROW_DTYPE` rows (from a map on the same grid) whose ids are new; how many were."""
        ids = rows["id"].tolist()
        keep = [k for k, sid in enumerate(ids) if sid not in self._row_of]
        if len(set(ids[k] for k in keep)) < len(keep):  # the same id twice in the batch: first wins
            first: dict[int, int] = {}
            for k in keep:
                first.setdefault(ids[k], k)
            keep = sorted(first.values())
        if not keep:
            return 0
        rows = rows if len(keep) == len(ids) else rows[np.asarray(keep)]
        self._check_wind(rows)
        self._append(rows)
        return len(keep)

    def _check_wind(self, rows: np.ndarray) -> None:
        """A map in the plume frame takes only samples with a measured wind (direction finite, speed > 0)."""
        if self.frame is None:
            return
        ok = np.isfinite(rows["wind_dir"]) & np.isfinite(rows["wind_speed"]) & (rows["wind_speed"] > 0)
        if not ok.all():
            bad = rows[np.argmin(ok)]
            raise InputError("sample.wind", (float(bad["wind_dir"]), float(bad["wind_speed"])),
                             "the wind measured with the sample (direction deg, speed > 0 m/s): a map in the "
                             "plume frame (sampling.map_frame = \"plume\") re-projects every sample with it")

    def state_dict(self) -> dict:
        """The samples (one array per column of :data:`ROW_DTYPE`, insertion order) and the own counter."""
        rows = self.export_rows()
        return {"columns": {name: rows[name] for name in ROW_DTYPE.names}, "own_seq": int(self._own_seq)}

    def load_state(self, d: dict) -> None:
        """Restore what :meth:`state_dict` returned into this empty map, after checking the rows fit its grid."""
        cols = d["columns"]
        k = len(cols["id"])
        rows = np.empty(k, dtype=ROW_DTYPE)
        for name in ROW_DTYPE.names:
            if name in _OPTIONAL_COLUMNS and name not in cols:
                rows[name] = math.nan
                continue
            if len(cols[name]) != k:
                raise ValueError(f"map {self.vehicle}: column {name} has {len(cols[name])} rows, not {k}")
            rows[name] = cols[name]
        g = self.grid
        if k and ((rows["iy"] < 0).any() or (rows["iy"] >= g.ny).any() or (rows["ix"] < 0).any()
                  or (rows["ix"] >= g.nx).any() or not np.isfinite(rows["z"]).all()):
            raise ValueError(f"map {self.vehicle} has samples off its grid or non-finite values")
        if len(self) != 0 or self.import_rows(rows) != k:
            raise ValueError(f"map {self.vehicle}: not empty, or duplicate sample ids")
        self._own_seq = int(d["own_seq"])

    def merge(self, other: "ProbabilisticMap") -> int:
        """Union with ``other``'s samples (in place); returns how many were new."""
        return self.absorb(other, 0, None)

    def copy(self) -> "ProbabilisticMap":
        """An independent map with the same samples and settings."""
        out = ProbabilisticMap(self.grid, self.vehicle, sigma2=self.sigma2, floor=self.floor,
                               estimator=self.estimator, bucket_cells=self._bucket, process_noise=self.process_noise,
                               frame=self.frame)
        out.merge(self)
        out._own_seq = self._own_seq
        return out

    def _append(self, rows: np.ndarray) -> None:
        """Append :data:`ROW_DTYPE` rows (already de-duplicated and validated) and index them."""
        k = rows.size
        if self._n + k > self._rows.size:
            grown = np.empty(max(2 * self._rows.size, self._n + k), dtype=ROW_DTYPE)
            grown[: self._n] = self._rows[: self._n]
            self._rows = grown
        lo, hi = self._n, self._n + k
        self._rows[lo:hi] = rows
        self._t_max = max(self._t_max, float(rows["t"].max()))
        b = self._bucket
        key = self._rows[["t", "id"]]
        for row, s, cy, cx, v in zip(range(lo, hi), rows["id"].tolist(), rows["iy"].tolist(),
                                     rows["ix"].tolist(), rows["vehicle"].tolist()):
            self._row_of[s] = row
            self._buckets.setdefault((cy // b, cx // b), []).append(row)
            if v not in self._newest or tuple(key[row]) > tuple(key[self._newest[v]]):
                self._newest[v] = row
            if self._newest_row < 0 or tuple(key[row]) > tuple(key[self._newest_row]):
                self._newest_row = row
        self._n = hi
        if self.frame is not None and self.frame.spread is not None and np.isfinite(rows["wind_class"]).any():
            if self._history is None or not self._history.agrees(rows["t"], rows["wind_class"]):
                self._history = StabilityHistory.of(self._rows["t"][:hi], self._rows["wind_class"][:hi])

    # --- queries ---------------------------------------------------------------------------
    def last_seen(self, vehicle: int) -> tuple[float, float, float] | None:
        """``(t, x, y)`` of ``vehicle``'s latest sample in this map (s, m), or None if it has none.

        What this map's owner can know of where a teammate is: its newest shared sample.
        """
        row = self._newest.get(int(vehicle))
        if row is None:
            return None
        r = self._rows[row]
        return float(r["t"]), float(r["x"]), float(r["y"])

    @property
    def now(self) -> float:
        """The newest sample time the map holds, s (``-inf`` when empty): the age weights' "now"."""
        return self._t_max

    def samples_in(self, window: Window, t_now: float | None = None) -> SampleView:
        """The samples whose cell lies in ``window`` (which may extend beyond the grid), by id.

        With process noise each carries its age weight at ``t_now`` (s; default :attr:`now`). In
        the plume frame: the samples whose *re-projected* cell lies in ``window``, with their
        re-projected positions, cells and values (:meth:`projected`)."""
        if self.frame is not None and self._n:
            p = self.projected()
            keep = p.inside & (p.iy >= window.iy0) & (p.iy < window.iy1) & (p.ix >= window.ix0) & (p.ix < window.ix1)
            return self._view(np.flatnonzero(keep), t_now, p)
        b = self._bucket
        rows: list[int] = []
        for by in range(window.iy0 // b, (window.iy1 - 1) // b + 1):
            for bx in range(window.ix0 // b, (window.ix1 - 1) // b + 1):
                rows.extend(self._buckets.get((by, bx), ()))
        r = np.asarray(rows, dtype=np.int64)
        iy, ix = self._rows["iy"][r], self._rows["ix"][r]
        keep = (iy >= window.iy0) & (iy < window.iy1) & (ix >= window.ix0) & (ix < window.ix1)
        return self._view(r[keep], t_now)

    def stats(self, window: Window, estimator: Estimator | None = None, t_now: float | None = None) -> CellStats:
        """Cell statistics (mean, variance of log10 c) over ``window`` from the samples that reach it,
        as the map stands at ``t_now`` s (default :attr:`now`; matters only with process noise)."""
        est = estimator if estimator is not None else self.estimator
        return est.estimate(self.samples_in(window.grown(est.reach), t_now), window, self.sigma2, self.prior_mean)

    def projected(self) -> "_Projection":
        """The samples re-projected to the reference wind (plume frame only): the newest sample's
        wind on the frame's lattice. All rows are re-projected when the reference changes, new rows
        appended otherwise; cells outside the grid are marked (``inside`` False)."""
        newest = self._rows[self._newest_row]
        ref = self.frame.reference(float(newest["wind_dir"]), float(newest["wind_speed"]), float(newest["t"]),
                                   self._history)
        p = self._projection
        if p is None or p.ref != ref:
            p = self._projection = _Projection(ref, np.empty(0), np.empty(0), np.empty(0), np.empty(0, np.int64),
                                               np.empty(0, np.int64), np.empty(0, bool))
        if p.x.size < self._n:
            self._projection = p = p.extended(self, p.x.size, self._n)
        return p

    def _view(self, rows: np.ndarray, t_now: float | None = None, projection: "_Projection | None" = None) -> SampleView:
        """Columns of ``rows`` sorted by id (positions, cells and values of ``projection`` if given);
        with process noise, their age weights at ``t_now``."""
        order = np.argsort(self._rows["id"][rows], kind="stable")
        rows = rows[order]
        picked = self._rows[rows]
        weight = None
        if self.process_noise > 0:
            now = self._t_max if t_now is None else float(t_now)
            weight = age_weight(now - picked["t"], self.sigma2, self.process_noise)
        cols = {name: picked[name] for name in ("id", "vehicle", "t", "x", "y", "z", "iy", "ix")}
        if projection is not None:
            cols.update(x=projection.x[rows], y=projection.y[rows], z=projection.z[rows], iy=projection.iy[rows],
                        ix=projection.ix[rows])
        return SampleView(**cols, weight=weight)


@dataclass(frozen=True)
class _Projection:
    """A map's samples (insertion rows ``[0, len)``) re-projected to the reference wind ``ref``:
    positions m, log10 values, cells (clipped) and whether the position lies in the work area."""

    ref: tuple
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    iy: np.ndarray
    ix: np.ndarray
    inside: np.ndarray

    def extended(self, m: ProbabilisticMap, lo: int, hi: int) -> "_Projection":
        """This projection with ``m``'s rows ``[lo, hi)`` added."""
        r = m._rows[lo:hi]
        x, y, z = m.frame.project(r["x"], r["y"], r["z"], r["wind_dir"], r["wind_speed"], self.ref, m.prior_mean,
                                  r["t"], r["wind_class"])
        g = m.grid
        inside = (x >= g.xmin) & (x <= g.xmax) & (y >= g.ymin) & (y <= g.ymax)
        iy, ix = g.cell_of(x, y)
        return _Projection(self.ref, *(np.concatenate([a, b]) for a, b in
                                       ((self.x, x), (self.y, y), (self.z, z), (self.iy, np.asarray(iy, np.int64)),
                                        (self.ix, np.asarray(ix, np.int64)), (self.inside, inside))))
