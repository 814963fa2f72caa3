"""What seed 001 (Kumaran 2009) reports for the steady sheared states: Tables 1 and 2, the families.

The numbers the workflow ``workflows/kumaran2009.py`` compares against, and the (e_n, e_t)
families and box sizes its figures are drawn for.  e_t = −1 is a smooth sphere, e_t = 1 a
perfectly rough one.
"""
from __future__ import annotations

import math

#: seed 001 Table 1: φ_max without overlaps (the transcription's smooth "0.90, 0.63" and
#: "0.50, 0.56" rows are e_n = 0.98 and 0.60: the table lists the same e_n for both kinds)
PAPER_T1 = {(0.98, 1.0): 0.60, (0.95, 1.0): 0.594, (0.90, 1.0): 0.586, (0.80, 1.0): 0.574,
            (0.70, 1.0): 0.572, (0.60, 1.0): 0.564, (0.90, 0.90): 0.572, (0.80, 0.80): 0.572,
            (0.98, -1.0): 0.63, (0.95, -1.0): 0.62, (0.90, -1.0): 0.60, (0.80, -1.0): 0.60,
            (0.70, -1.0): 0.57, (0.60, -1.0): 0.56}
#: seed 001 Table 2: (φ_ad, a, ν0*, average error)
PAPER_T2 = {(0.98, 1.0): (0.612, 0.98, 11.69, 4.17e-6), (0.95, 1.0): (0.604, 1.11, 8.510, 1.22e-4),
            (0.90, 1.0): (0.593, 1.09, 10.14, 9.97e-5), (0.80, 1.0): (0.585, 1.32, 6.590, 1.88e-4),
            (0.70, 1.0): (0.583, 1.59, 4.699, 2.83e-5), (0.60, 1.0): (0.581, 1.46, 9.790, 4.92e-4),
            (0.90, 0.90): (0.589, 1.23, 7.185, 4.75e-4), (0.80, 0.80): (0.585, 2.36, 0.778, 1.42e-3),
            (0.98, -1.0): (0.629, 1.00, 10.78, 2.24e-4), (0.95, -1.0): (0.622, 1.01, 10.91, 1.94e-5),
            (0.90, -1.0): (0.620, 1.15, 8.475, 3.81e-5), (0.80, -1.0): (0.614, 1.30, 6.411, 4.20e-5),
            (0.70, -1.0): (0.601, 1.25, 7.101, 1.59e-5), (0.60, -1.0): (0.595, 1.39, 5.575, 2.88e-5)}
E_N = (0.98, 0.95, 0.90, 0.80, 0.70, 0.60)
#: (e_n, e_t) of every family: smooth, rough e_t = 1, rough e_t = e_n
FAMILIES = ([(a, -1.0) for a in E_N] + [(a, 1.0) for a in E_N] + [(0.90, 0.90), (0.80, 0.80)])
#: the Table 2 sweep of the speed target: smooth and rough e_t = 1
TABLE2_FAMILIES = [(a, -1.0) for a in E_N] + [(a, 1.0) for a in E_N]
#: the order parameters (Figs 3–4): these e_n and box sizes
ORDER_E_N = (0.98, 0.95, 0.90, 0.80)
ORDER_N = (256, 500, 1372)


def paper_top(e_n: float, e_t: float) -> float:
    """The paper's φ_max of a family (:data:`PAPER_T1`) rounded down to the 0.01 grid.

    Parameters
    ----------
    e_n, e_t : float
        The family (a key of :data:`PAPER_T1`).

    Returns
    -------
    float
        The largest φ of the 0.01 grid not above the paper's φ_max.
    """
    return math.floor(PAPER_T1[(e_n, e_t)] * 100 + 1e-6) / 100
