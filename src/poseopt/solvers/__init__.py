"""Solvers of the horizon NLP behind one protocol (``base.py``): IPOPT and real-time iterations."""
