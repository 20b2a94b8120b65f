"""The paper's methods A-D behind one registry (``registry.py``), and the drivers of C and D."""

from poseopt.methods.registry import METHODS, MethodSpec

__all__ = ["METHODS", "MethodSpec"]
