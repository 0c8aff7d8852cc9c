"""forcelfd: teach robots how hard to grip, by demonstration and by self-supervised slip adaptation.

The core holds the data types, the plugin registry, the experiment runner, files
and plots. Plugins live in the packages ``sensors``, ``learners`` and ``robots``
(and in any installed package that declares a ``forcelfd.plugins`` entry point).
"""

from forcelfd.errors import (ConfigError, DataError, FileFormatError, ForcelfdError,
                             PluginNotFoundError)
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.robot import Robot, RobotCommand, RobotObservation
from forcelfd.task import TaskConfig
from forcelfd.types import ContactState, Demonstration, DemonstrationSet, Trajectory

__version__ = "0.1.0"

__all__ = ["ConfigError", "DataError", "FileFormatError", "ForcelfdError", "PluginNotFoundError",
           "param", "register", "Robot", "RobotCommand", "RobotObservation", "TaskConfig",
           "ContactState", "Demonstration", "DemonstrationSet", "Trajectory", "__version__"]
