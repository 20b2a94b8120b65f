"""How things run: Ctrl-C, progress bars, processes side by side, CasADi calls on NumPy buffers."""
