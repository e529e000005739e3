"""Guided policy search for end-to-end visuomotor policies (Levine et al., JMLR 2016).

Trajectory math runs in float64 (enabled here, for the whole process, as JAX requires);
networks use float32 explicitly.
"""

import jax

jax.config.update("jax_enable_x64", True)

__version__ = "0.0.1"
__all__ = ["__version__"]
