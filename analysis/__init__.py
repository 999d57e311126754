"""Symbolic derivations, Lipschitz and stability checks, study reports."""
