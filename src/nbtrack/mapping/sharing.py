"""Sharing samples between vehicles over the communication graph (paper III-A, SPEC decision 5).

Vehicles closer than the communication range (4000 m) are linked; data flows without delay over
every connected component of that graph (multi-hop relay), so after :meth:`Exchange.share` every
member of a component holds the union of the component's samples.

The exchange is incremental (see :class:`Exchange`): a step costs O(new rows x members), not
O(all samples).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import InputError
from .map import ProbabilisticMap

#: Physical communication range of the paper, m.
COMM_RANGE_M = 4000.0


def comm_components(positions, comm_range: float = COMM_RANGE_M) -> list[list[int]]:
    """Connected components of the graph linking vehicles within ``comm_range`` m.

    ``positions`` is ``(n, 2)`` in m. Components are lists of vehicle indices, each sorted, in
    order of their smallest member.
    """
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    if not comm_range > 0:
        raise InputError("comm_range", comm_range, "> 0 m")
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
    adj = d2 <= comm_range * comm_range
    n = len(p)
    if adj.all():  # the usual case in a mission: one connected team
        return [list(range(n))] if n else []
    return components(adj)


def components(adj) -> list[list[int]]:
    """Connected components of a symmetric boolean adjacency matrix ``(n, n)``.

    Components are sorted lists of vertex indices, in order of their smallest member.
    """
    rows = np.asarray(adj, dtype=bool).tolist()
    n = len(rows)
    label = [-1] * n
    out: list[list[int]] = []
    for root in range(n):  # depth-first search; n is a team size, plain Python is fastest
        if label[root] >= 0:
            continue
        label[root] = len(out)
        stack, comp = [root], []
        while stack:
            v = stack.pop()
            comp.append(v)
            for w, linked in enumerate(rows[v]):
                if linked and label[w] < 0:
                    label[w] = label[root]
                    stack.append(w)
        out.append(sorted(comp))
    return out


class Exchange:
    """Incremental sample exchange inside communication components, for a fixed team of maps.

    Parameters
    ----------
    maps:
        One map per vehicle, index = vehicle index in ``positions``; all on the same grid.

    For every ordered pair ``(i, j)`` the exchange remembers how many of map ``j``'s insertion rows
    map ``i`` is known to hold. A pass over a component gathers each member's rows beyond the
    smallest such count once, and gives every member the ones it lacks; afterwards every member
    holds the component's union, so all counts inside the component move to the new lengths and
    relayed copies are never looked at again. A step costs O(new rows x members).
    """

    def __init__(self, maps: Sequence[ProbabilisticMap]):
        self.maps = list(maps)
        for m in self.maps[1:]:
            if m.grid != self.maps[0].grid:
                raise InputError("maps[].grid", m.grid, f"the same grid for all maps ({self.maps[0].grid})")
        n = len(self.maps)
        self._seen = np.zeros((n, n), dtype=np.int64)  # rows of map j that map i holds

    @property
    def seen(self) -> np.ndarray:
        """A copy of the progress matrix: ``seen[i, j]`` rows of map ``j`` that map ``i`` holds."""
        return self._seen.copy()

    def state_dict(self) -> dict:
        """The progress matrix (checkpoints)."""
        return {"seen": self.seen}

    def load_state(self, d: dict) -> None:
        """Restore the progress matrix of :meth:`state_dict`: shape (n, n) of non-negative integers."""
        s = np.asarray(d["seen"])
        n = len(self.maps)
        if s.shape != (n, n) or not np.issubdtype(s.dtype, np.integer) or (s < 0).any():
            raise InputError("exchange.seen", s.shape, f"an ({n}, {n}) array of row counts >= 0")
        self._seen = s.astype(np.int64).copy()

    def share(self, positions, comm_range: float = COMM_RANGE_M) -> list[list[int]]:
        """Share within the components of the range graph of ``positions``; returns the components."""
        if np.shape(positions) != (len(self.maps), 2):
            raise InputError("positions", np.shape(positions), f"shape ({len(self.maps)}, 2), m")
        comps = comm_components(positions, comm_range)
        self.share_components(comps)
        return comps

    def share_components(self, components: Sequence[Sequence[int]]) -> int:
        """Make every member of each component hold the union of the component's samples.

        Returns the number of samples copied (summed over receivers).
        """
        copied = 0
        for comp in components:
            if len(comp) > 1:
                copied += self._share_one(list(comp))
        return copied

    def _share_one(self, comp: list[int]) -> int:
        """One component: gather the rows some member may lack, hand each member what it lacks."""
        c = np.asarray(comp)
        sizes = np.array([len(self.maps[j]) for j in comp], dtype=np.int64)
        seen = self._seen[np.ix_(c, c)]
        np.fill_diagonal(seen, np.iinfo(np.int64).max)
        lo = seen.min(axis=0)  # per sender: rows before lo are held by every other member
        senders = np.flatnonzero(lo < sizes)
        if senders.size == 0:
            return 0
        blocks = [self.maps[comp[k]].export_rows(int(lo[k]), int(sizes[k])) for k in senders]
        pool = np.concatenate(blocks) if len(blocks) > 1 else blocks[0]
        copied = sum(self.maps[i].import_rows(pool) for i in comp)
        after = np.array([len(self.maps[j]) for j in comp], dtype=np.int64)
        self._seen[np.ix_(c, c)] = after[None, :]
        return copied
