"""Electrical drive power, eq. (4.8)-(4.12) with gears, eq. (5.16)-(5.18).

Per joint i, with motor torque tau_m = tau / K_g and motor speed qd_m = K_g qd:

    P_loss,i = K_a,i tau_m,i^2 = K_a,i tau_i^2 / K_g,i^2      (copper loss in the armature)
    P_mech,i = K_b,i tau_m,i qd_m,i = K_b,i tau_i qd_i          (gears cancel, eq. 5.18)
    P_w = sum_i P_loss,i + P_mech,i

All matrices are diagonal (one drive per joint), as in the paper.  P_mech is negative while a
drive brakes; E = integral of P_w then counts the energy fed back (regeneration).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class DriveModel:
    """Diagonal drive constants, one entry per joint (SI units)."""

    ka: tuple[float, ...]  # [W/(N m)^2] or [W/N^2]: K_a = K_t^-T R K_t^-1
    kb: tuple[float, ...]  # [-]: K_b = K_t^-T K_emf, 1 for SI motor constants
    gear: tuple[float, ...]  # [-]: K_g, motor turns per joint turn

    @property
    def n(self) -> int:
        return len(self.ka)

    def subset(self, indices: list[int]) -> DriveModel:
        """The drives of some joints only (e.g. the 3-joint robot's)."""
        pick = lambda v: tuple(v[i] for i in indices)  # noqa: E731
        return DriveModel(pick(self.ka), pick(self.kb), pick(self.gear))

    @property
    def loss_coefficients(self) -> np.ndarray:
        """K_a / K_g^2 per joint [W/(N m)^2] or [W/N^2]: P_loss,i = this_i tau_i^2."""
        return np.asarray(self.ka, float) / np.asarray(self.gear, float) ** 2

    @cached_property
    def joint_power(self) -> ca.Function:
        """(tau, qd) -> (P_loss per joint, P_mech per joint), eq. (5.18) per drive."""
        tau, qd = ca.SX.sym("tau", self.n), ca.SX.sym("qd", self.n)
        loss = ca.DM(self.loss_coefficients) * tau**2
        mech = ca.DM(self.kb) * tau * qd
        return ca.Function("joint_power", [tau, qd], [loss, mech], ["tau", "qd"], ["P_loss", "P_mech"])

    @cached_property
    def power(self) -> ca.Function:
        """(tau, qd) -> (P_w, P_loss, P_mech) summed over the drives, eq. (5.15)/(5.18)."""
        tau, qd = ca.SX.sym("tau", self.n), ca.SX.sym("qd", self.n)
        loss, mech = self.joint_power(tau, qd)
        p_loss, p_mech = ca.sum1(loss), ca.sum1(mech)
        return ca.Function(
            "power", [tau, qd], [p_loss + p_mech, p_loss, p_mech], ["tau", "qd"], ["P_w", "P_loss", "P_mech"]
        )

    def evaluate(self, tau: np.ndarray, qd: np.ndarray) -> dict[str, np.ndarray]:
        """Powers for a batch of samples (rows): P_w, P_loss, P_mech (N,) and per joint (N, n)."""
        tau, qd = np.atleast_2d(tau), np.atleast_2d(qd)
        loss, mech = self.joint_power.map(tau.shape[0])(tau.T, qd.T)
        loss, mech = np.asarray(loss).T, np.asarray(mech).T
        return {
            "P_loss": loss.sum(axis=1),
            "P_mech": mech.sum(axis=1),
            "P_w": loss.sum(axis=1) + mech.sum(axis=1),
            "P_joint": loss + mech,
        }
