"""Learners (forcelfd plugins of kind ``learner``).

Importing this package registers the built-in learners. :class:`GMMRegressor` (``learners.GMMRegressor``)
is imported on first use: it builds on scikit-learn, which takes about a second to import, and a run
without a Gaussian mixture (``cup_water``, the command line's listings) does not need it.
"""
from learners import gmm_gmr  # noqa: F401
from learners import hebbian  # noqa: F401
from learners import tp_gmm  # noqa: F401

__all__ = ["GMMRegressor"]


def __getattr__(name: str):
    if name == "GMMRegressor":
        from learners.gmr import GMMRegressor

        return GMMRegressor
    raise AttributeError(f"module 'learners' has no attribute {name!r}")
