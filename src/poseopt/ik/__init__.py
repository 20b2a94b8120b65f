"""The inverse-kinematics methods of the paper's Sect. 4: A (pseudo-inverse) and B (energy IK)."""

from poseopt.ik.energy import energy_ik
from poseopt.ik.pseudo_inverse import pseudo_inverse_ik

__all__ = ["energy_ik", "pseudo_inverse_ik"]
