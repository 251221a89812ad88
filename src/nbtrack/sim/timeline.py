"""Metrics in time (issue 16): the map as it stands at t against the truth at t.

Every ``output.metrics_interval`` s of mission time the run reconstructs the team's map as it
is at ``t`` (:func:`nbtrack.metrics.reconstruct_at`: the samples taken so far that the process
noise has not yet made useless, age-weighted; with ``sampling.process_noise = 0`` every sample
taken so far, i.e. the static reconstruction of SPEC decision 11), takes the true field at ``t``
(a dynamic field's :meth:`frame` at field time ``start + t``; a static field is its own frame) and
records per level one row of :data:`nbtrack.metrics.TIME_COLUMNS`. One reconstruction serves
every level; a static field's true contours are computed once.

The rows live in the :class:`~nbtrack.sim.recorder.Recorder` (``over_time``), so checkpoints carry
them and a resumed run writes the same ``metrics_over_time.csv``. The row at the end of the run
is computed from the final reconstruction when the results are evaluated.
"""

from __future__ import annotations

import math

import numpy as np

from .. import metrics
from ..grid import Grid
from ..plume import Field
from ..scenario import Scenario
from .frame import plume_frame, samples_in_frame
from .recorder import Recorder


def field_time(scn: Scenario, t_s: float) -> float:
    """Field time (s) of mission time ``t_s``: ``plume_options.field_start + t`` (issue 16A's clock)."""
    return float(scn.plume_options.field_start) + float(t_s)


def truth_at(scn: Scenario, fld, t_s: float) -> Field:
    """The whole-grid true field at mission time ``t_s`` (the field itself when it is static)."""
    if not getattr(fld, "is_dynamic", False):
        return fld
    return fld.frame(field_time(scn, t_s))


class Timeline:
    """Computes the rows of ``metrics_over_time.csv`` for a mission of ``scn`` in ``fld``."""

    def __init__(self, scn: Scenario, fld):
        self.scenario, self.field = scn, fld
        self.frame = plume_frame(scn, fld)  # None: the ground frame
        self.interval = float(scn.output.metrics_interval)
        self._truth: tuple[object, np.ndarray, dict] | None = None  # (frame, log10 field, level -> contour)
        self._keep = {float(h) * 3600.0 for h in scn.output.snapshot_hours}
        #: The maps made at the snapshot times (``output.snapshot_hours``, s -> log10 field), so the
        #: figures at the end reuse them (only those made in this process: a resumed run remakes the rest).
        self.kept: dict[float, np.ndarray] = {}

    def due(self, t_s: float) -> bool:
        """True when ``t_s`` (> 0) is a multiple of ``output.metrics_interval``."""
        n = t_s / self.interval
        return t_s > 0 and abs(n - round(n)) < 1e-9

    def samples(self, rec: Recorder) -> dict[str, np.ndarray]:
        """The recorded samples as columns ``t, x, y, z`` (s, m, m, measured log10 kg/m^3)."""
        if not rec.samples:
            return {k: np.empty(0) for k in "txyz"}
        a = np.asarray([r[:5] for r in rec.samples], dtype=float)
        return {"t": a[:, 0], "x": a[:, 2], "y": a[:, 3], "z": np.log10(a[:, 4])}

    def in_frame(self, s: dict[str, np.ndarray], t_s: float) -> dict[str, np.ndarray]:
        """The samples as the map sees them at ``t_s``: re-projected in the plume frame
        (:func:`~nbtrack.sim.frame.samples_in_frame`), as taken in the ground frame."""
        return samples_in_frame(self.frame, self.scenario, self.field, s, t_s)

    def reconstruction(self, s: dict[str, np.ndarray], t_s: float, grid: Grid, level: float | None = None) -> np.ndarray:
        """The team's map at ``t_s`` as a field (log10 kg/m^3), :func:`nbtrack.metrics.reconstruct_at`
        of the samples :meth:`in_frame`, forgetting at ``level``'s q (default: ``sampling.process_noise``)."""
        sp = self.scenario.sampling
        s = self.in_frame(s, t_s)
        return metrics.reconstruct_at(t_s, s["t"], s["x"], s["y"], s["z"], grid, sp.floor_log10,
                                      sp.noise_variance, self.scenario.process_noise_of(level))

    def level_maps(self, s: dict[str, np.ndarray], t_s: float, estimate_log10: np.ndarray) -> dict[float, np.ndarray]:
        """The map at ``t_s`` of each level, forgetting at its q: ``estimate_log10`` (the map at
        ``sampling.process_noise``) where the level's q is that, else one reconstruction per distinct q."""
        scn = self.scenario
        by_q = {scn.sampling.process_noise: estimate_log10}
        for lv in scn.levels:
            q = scn.process_noise_of(lv)
            if q not in by_q:
                by_q[q] = self.reconstruction(s, t_s, self.field.grid, lv)
        return {lv: by_q[scn.process_noise_of(lv)] for lv in scn.levels}

    def rows(self, rec: Recorder, t_s: float, estimate_log10: np.ndarray | None = None,
             level_maps: dict[float, np.ndarray] | None = None) -> list[dict]:
        """One row per level at mission time ``t_s`` (``estimate_log10``: the reconstruction at
        ``t_s`` if already made; ``level_maps``: :meth:`level_maps` if already made)."""
        scn, grid = self.scenario, self.field.grid
        sp = scn.sampling
        s = self.samples(rec)
        if estimate_log10 is None:
            estimate_log10 = self.reconstruction(s, t_s, grid)
        if float(t_s) in self._keep:
            self.kept[float(t_s)] = estimate_log10
        maps = level_maps if level_maps is not None else self.level_maps(s, t_s, estimate_log10)
        seen = self.in_frame(s, t_s)  # where the map places them (coverage, the lag)
        truth, lines = self._truth_at(t_s)
        window = scn.output.coverage_window
        out = []
        for lv in scn.levels:
            used = metrics.alive_samples(t_s, s["t"], sp.noise_variance, scn.process_noise_of(lv))
            xy = np.column_stack([seen["x"][used], seen["y"][used]])
            out.append({"time_s": float(t_s), **metrics.scores_at(maps[lv], truth, grid, lv, xy, t_s - s["t"][used],
                                                                  window, lines.get(lv))})
        return out

    def _truth_at(self, t_s: float) -> tuple[np.ndarray, dict]:
        """The true log10 field at ``t_s`` and its contour per level (kept for the last frame)."""
        frame = truth_at(self.scenario, self.field, t_s)
        if self._truth is None or self._truth[0] is not frame:
            floor = self.scenario.sampling.floor
            truth = frame.log10(floor)
            lines = {lv: metrics.contour_points(truth, frame.grid, math.log10(lv), frame.grid.dx / 2)
                     for lv in self.scenario.levels}
            self._truth = (frame, truth, lines)
        return self._truth[1], self._truth[2]
