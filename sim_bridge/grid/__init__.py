"""Grids of MuJoCo runs on Ray: cases, runners (actors), the results store, plots."""
