"""Force sources and other sensors (forcelfd plugins of kind ``sensor``).

Importing this package registers the built-in sensors.
"""
from sensors import soft_fingertip, vision  # noqa: F401
from sensors import flexiforce, nail_gls  # noqa: F401
from sensors.gls import GLSForceEstimator  # noqa: F401
