"""Robot backends (forcelfd plugins of kind ``robot``).

Importing this package registers the built-in backends.
"""
from robots import panda  # noqa: F401
