"""Building blocks of the compiled loops: 3-vectors as tuples of floats, and a filter step.

A tuple of three floats lives in registers, so a kernel built on these
allocates nothing per step (a three-element numpy array is a heap object).
A 3 x 3 matrix is the tuple of its rows. Arrays index like tuples, so every
function here also takes numpy 3-vectors.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

Vec = tuple[float, float, float]
Mat = tuple[Vec, Vec, Vec]


@njit(cache=True)
def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def norm(a: Vec) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True)
def scale(k: float, a: Vec) -> Vec:
    return (k * a[0], k * a[1], k * a[2])


@njit(cache=True)
def divide(a: Vec, k: float) -> Vec:
    return (a[0] / k, a[1] / k, a[2] / k)


@njit(cache=True)
def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True)
def unit(a: Vec) -> Vec:
    return divide(a, norm(a))


@njit(cache=True)
def clip(a: Vec, limit: float) -> Vec:
    """Each component held within +-``limit``."""
    return (min(max(a[0], -limit), limit), min(max(a[1], -limit), limit),
            min(max(a[2], -limit), limit))


@njit(cache=True)
def mat_vec(m: Mat, v: Vec) -> Vec:
    """M v."""
    return (dot(m[0], v), dot(m[1], v), dot(m[2], v))


@njit(cache=True)
def mat_t_vec(m: Mat, v: Vec) -> Vec:
    """M^T v."""
    return add(add(scale(v[0], m[0]), scale(v[1], m[1])), scale(v[2], m[2]))


@njit(cache=True)
def solve(c0: Vec, c1: Vec, c2: Vec, b: Vec) -> Vec:
    """x with x_0 c0 + x_1 c1 + x_2 c2 = b (Cramer's rule on the columns c0, c1, c2)."""
    c12 = cross(c1, c2)
    det = dot(c0, c12)
    return (dot(b, c12) / det, dot(c0, cross(b, c2)) / det, dot(c0, cross(c1, b)) / det)


@njit(cache=True)
def load(array: np.ndarray, start: int) -> Vec:
    """The 3-vector ``array[start:start + 3]``."""
    return (array[start], array[start + 1], array[start + 2])


@njit(cache=True)
def store(array: np.ndarray, start: int, v: Vec) -> None:
    """Write ``v`` into ``array[start:start + 3]``."""
    array[start], array[start + 1], array[start + 2] = v[0], v[1], v[2]


@njit(cache=True)
def follow(value: float, target: float, bandwidth: float, h: float) -> float:
    """One step h of the first-order filter of ``bandwidth`` (rad/s) from value to target."""
    return value + (1.0 - math.exp(-bandwidth * h)) * (target - value)
