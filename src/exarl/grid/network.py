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

__all__ = ["PortNetwork", "BOLTED_FAULT", "small_solve", "solve_unit_plus_diag"]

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

    def solve_full(self, current: np.ndarray) -> np.ndarray:
        """All bus voltages for injections ``current`` (n_inj, B), pre-fault topology."""
        return self._zcols @ current


def small_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``a[:, :, s] x[:, s] = b[:, s]`` for every scenario ``s`` at once.

    ``a`` (n, n, B), ``b`` (n, B); Gaussian elimination without pivoting, vectorised over
    the scenarios (for the few nonlinear buses, n <= ~5, this beats a batched LAPACK
    call). The matrices here are ``I + Z_nn diag(Y)``: identity plus a small coupling,
    diagonally dominant, so pivoting is not needed. ``a`` is not modified.

    >>> a = np.array([[2.0, 1.0], [1.0, 3.0]])[:, :, None] * np.ones(2)
    >>> small_solve(a.astype(complex), np.array([[3.0, 3.0], [5.0, 5.0]], complex)).real.round(12)
    array([[0.8, 0.8],
           [1.4, 1.4]])
    """
    n = a.shape[0]
    aug = np.empty((n, n + 1) + a.shape[2:], np.result_type(a, b))
    aug[:, :n] = a
    aug[:, n] = b
    return _eliminate(aug)


def _eliminate(aug: np.ndarray) -> np.ndarray:
    """Solution of the augmented systems ``aug = [a | b]`` (n, n + 1, B), overwritten."""
    n = aug.shape[0]
    for k in range(n - 1):                  # forward elimination, right-hand side included
        f = aug[k + 1:, k] / aug[k, k]
        aug[k + 1:, k + 1:] -= f[:, None] * aug[k, k + 1:][None]
    x = aug[:, n]
    for k in range(n - 1, -1, -1):          # back substitution
        xk = x[k]
        for j in range(k + 1, n):           # explicit: n is small, a reduction call costs more
            xk -= aug[k, j] * x[j]
        xk /= aug[k, k]
    return x


def solve_unit_plus_diag(z: np.ndarray, y: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``(I + z[:, :, s] diag(y[:, s])) x[:, s] = b[:, s]`` for every scenario ``s``.

    ``z`` (n, n, B), ``y`` (n, B), ``b`` (n, B) complex; returns ``x`` (n, B). This is the
    nonlinear-bus system of the network solution (``z = Z_nn``, ``y`` the bus admittances).

    >>> z = np.full((2, 2, 1), 0.5 + 0j); y = np.array([[1.0], [2.0]], complex)
    >>> solve_unit_plus_diag(z, y, np.array([[1.0], [1.0]], complex)).real.round(12).ravel()
    array([0.4, 0.4])
    """
    n = z.shape[0]
    aug = np.empty((n, n + 1) + y.shape[1:], complex)
    np.multiply(z, y[None, :, :], out=aug[:, :n])
    aug.reshape(n * (n + 1), -1)[:: n + 2] += 1.0  # the diagonal: I + Z diag(y)
    aug[:, n] = b
    return _eliminate(aug)
