"""Sharing samples between vehicles over the communication graph (paper III-A, SPEC decision 5).

Vehicles closer than the communication range (4000 m) are linked; data flows without delay over
every connected component of that graph (multi-hop relay), so after :meth:`Exchange.share` every
member of a component holds the union of the component's samples.

The exchange is incremental: for each ordered pair it remembers how many of the sender's
insertion rows the receiver has already absorbed, so a step costs O(new rows) plus a check per
pair, not O(all samples).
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
    seen = np.zeros(len(p), dtype=bool)
    out: list[list[int]] = []
    for root in range(len(p)):
        if seen[root]:
            continue
        stack, comp = [root], []
        seen[root] = True
        while stack:
            v = stack.pop()
            comp.append(v)
            for w in np.flatnonzero(adj[v] & ~seen).tolist():
                seen[w] = True
                stack.append(w)
        out.append(sorted(comp))
    return out


class Exchange:
    """Incremental sample exchange inside communication components, for a fixed team of maps.

    Parameters
    ----------
    maps:
        One map per vehicle, index = vehicle index in ``positions``; all on the same grid.
    """

    def __init__(self, maps: Sequence[ProbabilisticMap]):
        self.maps = list(maps)
        n = len(self.maps)
        self._seen = np.zeros((n, n), dtype=np.int64)  # rows of map j that map i has absorbed

    def share(self, positions, comm_range: float = COMM_RANGE_M) -> list[list[int]]:
        """Share within the components of the range graph of ``positions``; returns the components."""
        if np.shape(positions) != (len(self.maps), 2):
            raise InputError("positions", np.shape(positions), f"shape ({len(self.maps)}, 2), m")
        comps = comm_components(positions, comm_range)
        self.share_components(comps)
        return comps

    def share_components(self, components: Sequence[Sequence[int]]) -> int:
        """Make every member of each component hold the union of the component's samples.

        Returns the number of samples copied. Sizes are snapshotted first, so what a member
        absorbs during this call is relayed onward at the next call only as duplicates (skipped).
        """
        copied = 0
        for comp in components:
            if len(comp) < 2:
                continue
            sizes = {j: len(self.maps[j]) for j in comp}
            for i in comp:
                for j in comp:
                    start = self._seen[i, j]
                    if i == j or start >= sizes[j]:
                        continue
                    copied += self.maps[i].absorb(self.maps[j], int(start), sizes[j])
                    self._seen[i, j] = sizes[j]
        return copied
