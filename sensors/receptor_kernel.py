"""The soft fingertip's receptor model of one tick as one compiled loop (optional: needs numba).

:class:`sensors.soft_fingertip.SoftFingertip` reads a tick as about twenty numpy calls on arrays of 24 to 288
values, each paying numpy's per-call overhead, and more of it inside a simulation loop whose physics step has
just emptied the caches. With numba installed (``pip install ".[fast]"``, also part of ``.[rl]``), a tick of a
period (every tick after an episode's first) runs instead as this one loop over the receptors: the same map of
the tick's loads onto each receptor's terms, the contact kernel, the texture, the rubber's low-pass, the
amplifier and the ADC, in the same order of float operations, so its voltages equal the numpy pass's
(``tests/sensors/test_soft_fingertip.py`` compares them; the ADC levels match unless an analog value lies
within float rounding of a level's edge). Without numba, or with ``sensor.kernel=numpy``, the numpy pass runs.
``python bench/gym.py`` times both (its ``receptors`` rows).

:func:`tick_kernel` compiles the loop on first use (about a second; numba caches it on disk after that).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = ["tick_kernel", "available", "map_columns"]

# the rows of a receptor's terms (soft_fingertip._model_factors) and of the filters' state, in that module's order
HD2, BEND, SLIP_BASE, LOCAL, SLIP_NEAR, TEXTURE, WAVES, N_WAVES = 0, 1, 2, 3, 4, 5, 6, 6
LP, RATE, N_STATE = 0, 2, 6

_compiled: Callable | None = None


def available() -> bool:
    """Whether numba is installed (the compiled kernel can run)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def tick_kernel() -> Callable:
    """The compiled one-tick receptor loop ``kernel(map, cols, n_cols, loads, state, a, weights, top_steps, lsb_v,
    rail_v, out)`` (see :func:`receptor_tick`); raises ImportError without numba."""
    global _compiled
    if _compiled is None:
        import numba

        _compiled = numba.njit(cache=True, nogil=True, error_model="numpy")(receptor_tick)
    return _compiled


def map_columns(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The loads each row of terms reads in the map ``m`` (F, 12 * 24, 8): ``cols`` (12, 8), the indices of the
    columns not zero for every receptor, in order (padded with -1), and ``n_cols`` (12,), how many. A term is then
    the sum of those columns' products alone: the same float as the whole row's, whose other products are 0."""
    rows = WAVES + N_WAVES
    used = (m.reshape(m.shape[0], rows, -1, m.shape[2]) != 0).any(axis=(0, 2))  # (12, 8)
    cols = np.full(used.shape, -1, dtype=np.int64)
    n_cols = used.sum(axis=1).astype(np.int64)
    for row in range(rows):
        cols[row, :n_cols[row]] = np.flatnonzero(used[row])
    return cols, n_cols


def receptor_tick(m: np.ndarray, cols: np.ndarray, n_cols: np.ndarray, loads: np.ndarray, state: np.ndarray,
                  a: np.ndarray, w: np.ndarray, top_steps: float, lsb_v: float, rail_v: float, out: np.ndarray) -> None:
    """One tick of a period for every receptor, in place (plain Python here; numba compiles it).

    ``m`` (F, 12 * 24, 8): the map of a tick's loads onto the receptors' terms, ``cols`` and ``n_cols`` the columns
    each row of terms reads (:func:`map_columns`); ``loads`` (F, 8): the tick's loads;
    ``state`` (F, 6, 24): the filters' state (low-passed strain N and stick-slip V, their change, ones, this tick's
    ADC noise), moved on here; ``a`` (F, 1, 24): the low-pass factors of the tick's period; ``w`` (F, 6, 24): the
    output weights of the state's rows for that period; ``top_steps``: the ADC's top level; ``lsb_v``, ``rail_v``:
    its step and rail (V). Writes the voltages (V) into ``out`` (F * 24,).
    """
    F, R = state.shape[0], state.shape[2]
    terms = np.empty(WAVES + N_WAVES)
    for f in range(F):
        for r in range(R):
            for row in range(WAVES + N_WAVES):
                s = 0.0
                k = row * R + r
                for q in range(n_cols[row]):
                    j = cols[row, q]
                    s += m[f, k, j] * loads[f, j]
                terms[row] = s
            kernel = terms[HD2] ** -2.5
            waves = 0.0
            for q in range(N_WAVES):
                waves += math.sin(terms[WAVES + q])
            strain = terms[BEND] + (terms[LOCAL] + terms[TEXTURE] * waves) * kernel
            slip = terms[SLIP_BASE] + terms[SLIP_NEAR] * kernel
            change_strain = (strain - state[f, LP, r]) * a[f, 0, r]
            change_slip = (slip - state[f, LP + 1, r]) * a[f, 0, r]
            state[f, RATE, r] = change_strain
            state[f, RATE + 1, r] = change_slip
            state[f, LP, r] += change_strain
            state[f, LP + 1, r] += change_slip
            level = 0.0
            for q in range(N_STATE):
                level += state[f, q, r] * w[f, q, r]
            level = min(max(level, 0.0), top_steps)
            out[f * R + r] = np.rint(level) * lsb_v - rail_v
