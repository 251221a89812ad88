"""A general discrete-time Mixed Logical Dynamical (MLD) system (paper eqs. 1b-1d).

    x+ = A x + B1 u + B2 delta + B3 z                      (1b)
    y  = C x + D1 u + D2 delta + D3 z                      (1c)
    E2 delta + E3 z <= E1 u + E4 x + E5                    (1d)

``x = [x_c, x_b]`` and ``u = [u_c, u_b]`` have continuous parts first and ``n_xb`` /
``n_ub`` binary parts last; ``delta`` is binary and ``z`` continuous.  This layer knows
nothing about vehicles; :mod:`nbtrack.control.tracking` builds one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import InputError


def _csr(m, shape: tuple[int, int], name: str) -> sp.csr_array:
    """Return ``m`` as a CSR array of ``shape`` (zeros when ``m`` is None)."""
    if m is None:
        return sp.csr_array(shape)
    out = sp.csr_array(m)
    if out.shape != shape:
        raise InputError(name, out.shape, f"shape {shape}")
    return out


@dataclass(frozen=True)
class MLDSystem:
    """Matrices of eqs. 1b-1d, stored sparse.

    ``row_labels`` names each row of (1d) (e.g. ``"dist"``, ``"com_upper"``) so models can
    report their problem size by kind; it has one label per row.
    """

    A: sp.csr_array
    B1: sp.csr_array
    B2: sp.csr_array
    B3: sp.csr_array
    E1: sp.csr_array
    E2: sp.csr_array
    E3: sp.csr_array
    E4: sp.csr_array
    E5: np.ndarray
    C: sp.csr_array
    D1: sp.csr_array
    D2: sp.csr_array
    D3: sp.csr_array
    n_xb: int = 0
    n_ub: int = 0
    row_labels: tuple[str, ...] = field(default=())

    @property
    def nx(self) -> int:
        """State dimension."""
        return self.A.shape[0]

    @property
    def nu(self) -> int:
        """Input dimension."""
        return self.B1.shape[1]

    @property
    def nd(self) -> int:
        """Number of auxiliary binaries delta."""
        return self.B2.shape[1]

    @property
    def nz(self) -> int:
        """Number of auxiliary continuous variables z."""
        return self.B3.shape[1]

    @property
    def nrows(self) -> int:
        """Number of mixed-integer inequalities (1d) per step."""
        return self.E5.shape[0]

    @property
    def ny(self) -> int:
        """Output dimension."""
        return self.C.shape[0]

    def next_state(self, x, u, delta, z) -> np.ndarray:
        """Eq. (1b): the successor state."""
        return self.A @ x + self.B1 @ u + self.B2 @ delta + self.B3 @ z

    def output(self, x, u, delta, z) -> np.ndarray:
        """Eq. (1c): the output."""
        return self.C @ x + self.D1 @ u + self.D2 @ delta + self.D3 @ z

    def slack(self, x, u, delta, z) -> np.ndarray:
        """Eq. (1d) as ``E1 u + E4 x + E5 - E2 delta - E3 z`` (>= 0 when it holds)."""
        return self.E1 @ u + self.E4 @ x + self.E5 - self.E2 @ delta - self.E3 @ z

    def count(self, label: str) -> int:
        """Number of (1d) rows with this label."""
        return sum(1 for lab in self.row_labels if lab == label)


def make_mld(A, B1, B2=None, B3=None, *, E1=None, E2=None, E3=None, E4=None, E5=None,
             C=None, D1=None, D2=None, D3=None, nd: int = 0, nz: int = 0,
             n_xb: int = 0, n_ub: int = 0, row_labels=None) -> MLDSystem:
    """Build an :class:`MLDSystem`, filling absent matrices with zeros of the right shape.

    ``nd`` / ``nz`` give the sizes of delta and z when B2 / B3 are None.
    """
    A = sp.csr_array(A)
    nx = A.shape[0]
    if A.shape != (nx, nx):
        raise InputError("A", A.shape, "a square matrix")
    B1 = _csr(B1, (nx, sp.csr_array(B1).shape[1]), "B1")
    nu = B1.shape[1]
    nd = sp.csr_array(B2).shape[1] if B2 is not None else nd
    nz = sp.csr_array(B3).shape[1] if B3 is not None else nz
    e5 = np.zeros(0) if E5 is None else np.asarray(E5, dtype=float).ravel()
    nr = e5.shape[0]
    ny = 0 if C is None else sp.csr_array(C).shape[0]
    labels = tuple(row_labels) if row_labels is not None else ("",) * nr
    if len(labels) != nr:
        raise InputError("row_labels", len(labels), f"{nr} labels, one per row of E5")
    return MLDSystem(
        A=A, B1=B1, B2=_csr(B2, (nx, nd), "B2"), B3=_csr(B3, (nx, nz), "B3"),
        E1=_csr(E1, (nr, nu), "E1"), E2=_csr(E2, (nr, nd), "E2"),
        E3=_csr(E3, (nr, nz), "E3"), E4=_csr(E4, (nr, nx), "E4"), E5=e5,
        C=_csr(C, (ny, nx), "C"), D1=_csr(D1, (ny, nu), "D1"),
        D2=_csr(D2, (ny, nd), "D2"), D3=_csr(D3, (ny, nz), "D3"),
        n_xb=int(n_xb), n_ub=int(n_ub), row_labels=labels,
    )
