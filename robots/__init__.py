"""Robot backends (forcelfd plugins of kind ``robot``).

Importing this package registers the built-in backends.
"""
from robots.quiet import c_output_silenced

with c_output_silenced():  # pybullet prints its build time on import
    import pybullet  # noqa: F401

from robots import panda  # noqa: F401, E402
from robots import mujoco_panda  # noqa: F401, E402  (registers; it needs the mujoco extra only when built)
