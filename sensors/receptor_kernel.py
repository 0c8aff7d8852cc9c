"""The soft fingertip's receptor model of one tick as one compiled loop (optional: needs numba).

:class:`sensors.soft_fingertip.SoftFingertip` reads a tick as about twenty numpy calls on arrays of 24 to 288
values, each paying numpy's per-call overhead, and more of it inside a simulation loop whose physics step has
just emptied the caches. With numba installed (``pip install ".[fast]"``, also part of ``.[rl]``), a tick of a
period (every tick after an episode's first) runs instead as this one loop over the receptors: the same map of
the tick's loads onto each receptor's terms (the columns each term reads: :func:`pack`), the contact kernel,
the texture, the rubber's low-pass, the amplifier and the ADC, the numpy pass's arithmetic within float rounding,
so its voltages equal the numpy pass's (``tests/sensors/test_soft_fingertip.py`` compares them; the ADC levels
match unless an analog value lies within float rounding of a level's edge; the Gymnasium env's episodes are the
same to the bit). Without numba, or with ``sensor.kernel=numpy``, the numpy pass runs. ``python bench/gym.py`` times
both (its ``receptors`` rows).

:func:`tick_kernel` compiles the loop on first use (about a second; numba caches it on disk after that), which a
sensor that will run it does when it is built: a vector env's workers, forked after their parent built its env,
inherit it.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable

import numpy as np

__all__ = ["tick_kernel", "available", "pack"]

# the rows of a receptor's terms (soft_fingertip._model_factors) and of the filters' state, in that module's order
HD2, BEND, SLIP_BASE, LOCAL, SLIP_NEAR, TEXTURE, WAVES, N_WAVES = 0, 1, 2, 3, 4, 5, 6, 6
LP, RATE, NOISE, N_STATE = 0, 2, 5, 6

_compiled: Callable | None = None


def available() -> bool:
    """Whether numba is installed (the compiled kernel can run)."""
    return importlib.util.find_spec("numba") is not None


def tick_kernel() -> Callable:
    """The compiled one-tick receptor loop ``kernel(coef, cols, starts, loads, state, top_steps, lsb_v, rail_v, draws,
    out)`` (see :func:`receptor_tick`); raises ImportError without numba."""
    global _compiled
    if _compiled is None:
        import numba

        kernel = numba.njit(cache=True, nogil=True, error_model="numpy")(receptor_tick)
        # compiled (or loaded from numba's cache) now, for the argument types a read passes: a process forked from
        # this one (a vector env's worker) inherits it instead of compiling it again
        rows = WAVES + N_WAVES
        kernel(np.zeros((1, 1, N_STATE + 1)), np.zeros(0, np.int64), np.zeros(rows + 1, np.int64), np.zeros((1, 8)),
               np.zeros((1, N_STATE, 1)), 1.0, 1.0, 1.0, np.zeros(2), np.zeros(1))
        _compiled = kernel
    return _compiled


def pack(m: np.ndarray, a: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The receptor model of one period as the compiled loop reads it, each receptor's numbers side by side.

    ``m`` (F, 12 * 24, 8): the map of a tick's loads onto the receptors' terms (rows of 24); ``a`` (F, 24): the
    low-pass factors of the period; ``w`` (F, 6, 24): the output weights of the filters' state rows. Returns ``coef``
    (F, 24, K + 7): per receptor its entries in the columns each row of terms reads (a column some receptor's row
    holds a number other than 0 in), row after row, then ``a``, then the six weights; ``cols`` (K,): the load each of
    those entries multiplies; ``starts`` (13,): where each row's entries begin (and the end). A term is the sum of
    those products alone: the same float as the whole row's, whose other products are 0.
    """
    F, rows = m.shape[0], WAVES + N_WAVES
    m4 = m.reshape(F, rows, -1, m.shape[2])                       # (F, 12, 24, 8)
    used = (m4 != 0).any(axis=(0, 2))                             # (12, 8): the loads each row reads
    pairs = np.argwhere(used)                                     # (K, 2) in row order, then column order
    starts = np.searchsorted(pairs[:, 0], np.arange(rows + 1)).astype(np.int64)
    coef = np.concatenate([np.moveaxis(m4[:, pairs[:, 0], :, pairs[:, 1]], 0, -1), a[..., None],
                           np.moveaxis(w, 1, -1)], axis=-1)
    return np.ascontiguousarray(coef), pairs[:, 1].astype(np.int64), starts


def receptor_tick(coef: np.ndarray, cols: np.ndarray, starts: np.ndarray, loads: np.ndarray, state: np.ndarray,
                  top_steps: float, lsb_v: float, rail_v: float, draws: np.ndarray, out: np.ndarray) -> None:
    """One tick of a period for every receptor, in place (plain Python here; numba compiles it).

    ``coef``, ``cols``, ``starts``: the period's model (:func:`pack`); ``loads`` (F, 8): the tick's loads; ``state``
    (F, 6, 24): the filters' state (low-passed strain N and stick-slip V, their change, ones, the ADC noise), moved
    on here; ``top_steps``: the ADC's top level; ``lsb_v``, ``rail_v``: its step and rail (V); ``draws`` (F * 25,):
    the tick's noise draws, the stick-slip bursts (F, read already) then the ADC noise (F * 24). Writes the voltages
    (V) into ``out`` (F * 24,). The arguments before ``draws`` stay the same over a period (the caller keeps them as
    one tuple).
    """
    F, R = state.shape[0], state.shape[2]
    n_terms = starts.shape[0] - 1
    k_a = starts[n_terms]  # the low-pass factor's column; the weights follow it
    terms = np.empty(n_terms)
    for f in range(F):
        for r in range(R):
            c = coef[f, r]
            for row in range(n_terms):
                s = 0.0
                for q in range(starts[row], starts[row + 1]):
                    s += c[q] * loads[f, cols[q]]
                terms[row] = s
            kernel = terms[HD2] ** -2.5
            waves = 0.0
            for q in range(N_WAVES):
                waves += math.sin(terms[WAVES + q])
            strain = terms[BEND] + (terms[LOCAL] + terms[TEXTURE] * waves) * kernel
            slip = terms[SLIP_BASE] + terms[SLIP_NEAR] * kernel
            a = c[k_a]
            change_strain = (strain - state[f, LP, r]) * a
            change_slip = (slip - state[f, LP + 1, r]) * a
            state[f, RATE, r] = change_strain
            state[f, RATE + 1, r] = change_slip
            state[f, LP, r] += change_strain
            state[f, LP + 1, r] += change_slip
            state[f, NOISE, r] = draws[F + f * R + r]
            level = 0.0
            for q in range(N_STATE):
                level += state[f, q, r] * c[k_a + 1 + q]
            level = min(max(level, 0.0), top_steps)
            out[f * R + r] = np.rint(level) * lsb_v - rail_v
