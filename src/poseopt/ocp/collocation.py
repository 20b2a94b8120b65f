"""Lagrange-polynomial collocation on Radau points (paper eq. 5.5-5.7, 5.9, 5.12).

On the unit interval tau in [0, 1] the state is the Lagrange polynomial (eq. 5.5-5.6) through
tau_0 = 0 and the collocation points tau_1..tau_d (Radau: tau_d = 1, so the interval's end is a
collocation point).  From the basis:

- ``C[r, j]`` = l_r'(tau_j): the time derivative at collocation point j is sum_r C[r, j] x_r / h;
- ``D[r]`` = l_r(1): the state at the interval's end (continuity, eq. 5.12); for Radau D = e_d;
- ``B[j]``: quadrature weights of the collocation points for integrals over the interval
  (Radau IIA weights b_j, exact for polynomials up to degree 2d - 2).

Torques collocated at tau_1..tau_d are the Lagrange polynomial of degree d - 1 through them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
from numpy.polynomial import Polynomial


def _lagrange_basis(nodes: np.ndarray) -> list[Polynomial]:
    basis = []
    for j, tj in enumerate(nodes):
        p = Polynomial([1.0])
        for m, tm in enumerate(nodes):
            if m != j:
                p *= Polynomial([-tm, 1.0]) / (tj - tm)
        basis.append(p)
    return basis


@dataclass(frozen=True)
class Collocation:
    """Collocation matrices of degree ``degree`` on ``scheme`` points."""

    degree: int = 4
    scheme: str = "radau"

    @cached_property
    def tau(self) -> np.ndarray:
        """[0, tau_1, ..., tau_d] on the unit interval."""
        return np.array([0.0] + list(ca.collocation_points(self.degree, self.scheme)))

    @cached_property
    def state_basis(self) -> list[Polynomial]:
        return _lagrange_basis(self.tau)

    @cached_property
    def C(self) -> np.ndarray:  # noqa: N802 - the paper's and CasADi's name
        """C[r, j] = l_r'(tau_j), (d+1, d+1); column 0 is the derivative at tau_0."""
        return np.array([[b.deriv()(t) for t in self.tau] for b in self.state_basis])

    @cached_property
    def D(self) -> np.ndarray:  # noqa: N802
        """D[r] = l_r(1): the state polynomial at the interval's end."""
        return np.array([b(1.0) for b in self.state_basis])

    @cached_property
    def B(self) -> np.ndarray:  # noqa: N802
        """Quadrature weights b_1..b_d of the collocation points on the unit interval."""
        basis = _lagrange_basis(self.tau[1:])
        return np.array([b.integ()(1.0) - b.integ()(0.0) for b in basis])

    def state_weights(self, tau: np.ndarray) -> np.ndarray:
        """(len(tau), d+1): the state polynomial at tau is weights @ [x_0, ..., x_d]."""
        return np.array([[b(t) for b in self.state_basis] for t in np.atleast_1d(tau)])

    def state_derivative_weights(self, tau: np.ndarray) -> np.ndarray:
        """(len(tau), d+1): d/dtau of the state polynomial at tau."""
        return np.array([[b.deriv()(t) for b in self.state_basis] for t in np.atleast_1d(tau)])

    def rates(self, values: np.ndarray, h: float, start: float = 0.0) -> np.ndarray:
        """d/dt of each interval's polynomial through ``values`` (K, d+1), at every collocation point.

        Rows like a trajectory's: ``start`` (the rate at t_0, which collocation does not fix), then
        interval by interval the d collocation points.
        """
        return np.concatenate([[start], (np.asarray(values) @ self.C[:, 1:]).ravel() / h])

    def control_weights(self, tau: np.ndarray) -> np.ndarray:
        """(len(tau), d): the torque polynomial through tau_1..tau_d evaluated at tau."""
        basis = _lagrange_basis(self.tau[1:])
        return np.array([[b(t) for b in basis] for t in np.atleast_1d(tau)])
