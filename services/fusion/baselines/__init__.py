"""The four baselines of Table V; each shares projection, grid and hysteresis with RGF."""
