"""Plots and the 3D viewer; each needs an optional extra and is imported only when used."""
