"""Test helpers for activesusp and for plugin authors: ``check_interaction`` (the properties
every interaction must have, one call) and ``CentralPairLaw`` (a pairwise plugin from a scalar
pair law); the NumPy references of the kernels live in the ``reference_*`` modules."""

from .check import CentralPairLaw, check_interaction

__all__ = ["CentralPairLaw", "check_interaction"]
