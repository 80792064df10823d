"""Solvers layer: how a model is integrated. Knows a model only through :mod:`drillnes.physics.field`."""
