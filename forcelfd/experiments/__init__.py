"""Built-in experiments (plugins of kind ``experiment``).

Each module registers one experiment; it gets its sensors, learners and robots
by name through the registry, never by importing a plugin package.
"""

from forcelfd.experiments import check  # noqa: F401  (registers)
from forcelfd.experiments import combined  # noqa: F401  (registers)
from forcelfd.experiments import compare  # noqa: F401  (registers)
from forcelfd.experiments import cup_water  # noqa: F401  (registers)
from forcelfd.experiments import pickplace  # noqa: F401  (registers)
