"""Guided policy search for end-to-end visuomotor policies.

Only the package skeleton exists so far; the trajectory-centric core arrives with issue 3.
"""

__version__ = "0.0.1"
__all__ = ["__version__"]
