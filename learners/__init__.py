"""Learners (forcelfd plugins of kind ``learner``).

Importing this package registers the built-in learners.
"""
from learners.gmr import GMMRegressor  # noqa: F401
from learners import gmm_gmr  # noqa: F401
from learners import hebbian  # noqa: F401
from learners import tp_gmm  # noqa: F401
