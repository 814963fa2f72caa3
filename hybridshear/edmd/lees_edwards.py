"""Lees–Edwards geometry (Lees & Edwards, J. Phys. C 5, 1921 (1972)): one place for the sliding images.

The image box above (below) the primary box is shifted in x by +δ(t) (−δ(t)) and moves with
+γ̇L_y (−γ̇L_y) in x.  δ(t) = δ₀ + γ̇ L_y t, with t relative to the clock's offset (the kernel
folds δ₀ modulo L_x now and then, see :func:`hybridshear.edmd.kernel._rebase`).  A particle that
leaves through the top re-enters at the bottom with x − δ and v_x − γ̇L_y (and the reverse); the
image counts (i_x, i_y, i_z) then unwrap a folded position as X = x + i_x L_x + i_y δ.

The ``njit`` helpers are inlined into the kernel (:mod:`hybridshear.edmd.kernel`: prediction
across the y boundary, the boundary crossing, the snapshot).  The convention itself — folding a
position back into the box (:func:`~hybridshear.lees_edwards.fold_y`) and unwrapping a folded one
(:func:`~hybridshear.lees_edwards.unwrap_x`) — lives in :mod:`hybridshear.lees_edwards`, below
every layer, so that the trajectory reader (:class:`hybridshear.io.trajectory.LEUnwrapper`) uses
the same functions; this module adds the helpers that read the kernel's parameter arrays.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from hybridshear.edmd.layout import DELTA0, GAMMA, LY, WX
from hybridshear.lees_edwards import fold_y, unwrap_x  # noqa: F401 (the kernel uses LE.fold_y)


@njit(cache=True, error_model="numpy", inline="always")
def offset(t, fp, clk):
    """x-shift δ of the image above at relative time t (not folded into [0, L_x))."""
    return clk[DELTA0] + fp[GAMMA] * fp[LY] * t


@njit(cache=True, error_model="numpy", inline="always")
def image_velocity(cross, fp):
    """x-velocity of the image ``cross`` boxes above (±1: above/below, 0: none): cross γ̇ L_y."""
    return cross * fp[GAMMA] * fp[LY]


@njit(cache=True, error_model="numpy", inline="always")
def first_column(cx, cross, delta, fp):
    """First of the five cell columns (unfolded) of the image layer ``cross`` = ±1 that can hold a
    neighbour of a particle in column cx: the layer is shifted by cross·δ, i.e. δ/w_x columns."""
    s = delta / fp[WX]
    if cross > 0:
        return int(math.floor(cx - s)) - 2
    return int(math.floor(cx + s)) - 1


@njit(cache=True, error_model="numpy", inline="always")
def cross_y(pos, vel, i, sgn, delta, fp):
    """Particle i left the box through the top (sgn = +1) or bottom (−1) and its y was moved by
    −sgn L_y: shift its x by −sgn δ and v_x by −sgn γ̇ L_y (the image it now represents)."""
    pos[i, 0] -= sgn * delta
    vel[i, 0] -= sgn * fp[GAMMA] * fp[LY]
