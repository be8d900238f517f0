"""Network solution with Norton-equivalent sources, reduced to a few *port* buses.

Generators are Norton sources (admittance in Y, current ``y E''`` injected), static
loads constant admittances in Y. Every bus with an injection (generators, motors,
controlled loads) is an *injection port*; buses whose voltage we need (observed,
recorded) are *output ports*. For a topology (pre-fault, or a bolted fault at bus k)
the solution ``V = Y^{-1} I`` restricted to the ports is a small dense matrix
``Z[ports, injections]``: one matrix-vector product per network solution and
scenario, whatever the size of the grid.

A fault is a shunt ``y_f`` at bus k, a rank-1 change of Y; its Z follows from the
pre-fault factorisation by Sherman-Morrison::

    Z_k = Z - z_col(k) z_row(k) y_f / (1 + y_f Z_kk)

so a batch with several fault buses costs one pre-fault LU and two solves per distinct
fault bus. GridPACK models a bolted fault as ``y_f = -j 1e9`` pu; we use the same.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from exarl.grid.models.base import jit

__all__ = ["PortNetwork", "BOLTED_FAULT", "lu_factor", "lu_solve"]

#: Shunt admittance of a bolted three-phase fault (pu), as in GridPACK.
BOLTED_FAULT = -1e9j


class PortNetwork:
    """Port-reduced impedance matrices of a network, one per topology.

    Parameters
    ----------
    y : (n_bus, n_bus) complex
        Full admittance matrix (network + generator Norton admittances + static loads).
    ports : (n_port,) int
        Bus indices whose voltages are computed.
    inj : (n_inj,) int
        Bus indices with current injections (each must also be a port).
    """

    def __init__(self, y: np.ndarray, ports: np.ndarray, inj: np.ndarray):
        self.y = np.asarray(y, complex)
        self.ports = np.asarray(ports, int)
        self.inj = np.asarray(inj, int)
        self._lu = sla.lu_factor(self.y)
        n = self.y.shape[0]
        e = np.zeros((n, len(self.inj)), complex)
        e[self.inj, np.arange(len(self.inj))] = 1.0
        self._zcols = sla.lu_solve(self._lu, e)  # Y^{-1}[:, inj]  (n, n_inj)
        self._cache: dict[tuple, np.ndarray] = {(-1, None): np.ascontiguousarray(self._zcols[self.ports])}

    def z(self, fault_bus: int = -1, y_fault: complex = BOLTED_FAULT) -> np.ndarray:
        """``Z[ports, inj]`` (n_port, n_inj) complex for no fault (-1) or a fault of shunt
        admittance ``y_fault`` (pu) at a bus index; memoised per (bus, y_fault)."""
        bus = int(fault_bus)
        key = (bus, None) if bus < 0 else (bus, complex(y_fault))
        if key not in self._cache:
            n = self.y.shape[0]
            ek = np.zeros(n, complex)
            ek[bus] = 1.0
            zcol = sla.lu_solve(self._lu, ek)            # Y^{-1} e_k
            zrow = sla.lu_solve(self._lu, ek, trans=1)   # e_k^T Y^{-1}  (Y^T solve)
            zkk = zcol[bus]
            z = self._zcols - np.outer(zcol, zrow[self.inj]) * (y_fault / (1.0 + y_fault * zkk))
            self._cache[key] = np.ascontiguousarray(z[self.ports])
        return self._cache[key]


@jit
def lu_factor(a, piv):
    """LU factors of the real square matrix ``a`` in place, with partial pivoting: row ``k``
    swapped with row ``piv[k]`` at elimination step ``k``; the unit lower triangle below the
    diagonal, the upper triangle on and above it. Returns False if a pivot is exactly 0."""
    n = a.shape[0]
    for k in range(n):
        p, big = k, abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                p, big = i, abs(a[i, k])
        piv[k] = p
        if big == 0.0:
            return False
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            f = a[i, k] * inv
            a[i, k] = f
            if f != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
    return True


@jit
def lu_solve(a, piv, b):
    """``b`` (n,) overwritten by the solution of ``A x = b`` from :func:`lu_factor`'s ``a``, ``piv``."""
    n = b.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(n):
        acc = b[i]
        for j in range(i):
            acc -= a[i, j] * b[j]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= a[i, j] * b[j]
        b[i] = acc / a[i, i]
