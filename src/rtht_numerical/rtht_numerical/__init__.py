"""Numerical substructure of the hybrid test (paper section 3.2)."""
