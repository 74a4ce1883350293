"""Where a loss began: the hinge of a continuous piecewise-linear fit to the running sums.

Fits P = c + γ0·Q + γ1·max(0, Q − Q_j) (continuous, piecewise linear in the running sums Q of
motion commanded and P of motion missing) for every candidate j in the last `span` samples and
returns the j with the least squared error: far more precise under noise than where the
detector's evidence first crossed its threshold. This module knows nothing but the sums.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def hinge_onset(prefix: Sequence[tuple[float, float, int]], span: int) -> int | None:
    """`prefix`: (P, Q, sample index) of the current segment's points, oldest first. The
    sample index of the best hinge among the last `span` points, or None when the points
    cannot tell (fewer than 3, or no motion)."""
    if len(prefix) < 3:
        return None
    arr = np.asarray(prefix, dtype=np.float64)
    p_y = arr[:, 0] - arr[:, 0].mean()
    q_a = arr[:, 1] - arr[0, 1]
    n = len(arr)
    cand = np.arange(max(0, n - 1 - span), n - 1)
    hinge = np.maximum(0.0, q_a[None, :] - q_a[cand][:, None])  # (J, N)
    hinge -= hinge.mean(axis=1, keepdims=True)
    q_c = q_a - q_a.mean()
    s_qq = float(q_c @ q_c)
    s_qp = float(q_c @ p_y)
    s_qh = hinge @ q_c
    s_hh = np.einsum("jn,jn->j", hinge, hinge)
    s_hp = hinge @ p_y
    det = s_qq * s_hh - s_qh * s_qh
    ok = det > 1e-12 * s_qq * s_hh
    if s_qq <= 0.0 or not ok.any():
        return None
    safe = np.where(ok, det, 1.0)
    b_q = (s_hh * s_qp - s_qh * s_hp) / safe
    b_h = (s_qq * s_hp - s_qh * s_qp) / safe
    explained = np.where(ok, b_q * s_qp + b_h * s_hp, -np.inf)
    return int(arr[cand[int(np.argmax(explained))], 2])
