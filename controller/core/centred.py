"""The centred sums the isolation fits need (controller.core.isolation), one segment of
consecutive samples at a time: its points are the running sums (A_v, A_w, P_v, P_w) of the
regressors and residuals of its samples, and the sums are of the products of the points'
deviations from their mean (one intercept per segment and channel), of the regressors A_v, A_w
and A_v ∓ A_w (the wheels') with themselves and with the residuals they explain, and Σ|P − P̄|².

`SegmentSums` keeps them up to date as a point joins at the segment's end or leaves at its start
(Welford's updates: each sum changes by the product of the point's deviations from the mean
without it and with it, so that no large sum is subtracted from another), or makes them afresh
in two passes (the mean, then the centred products); `Moments` adds them up over the segments
of a fit. This module knows nothing of hypotheses, robots or time.
"""

from __future__ import annotations

import math


class SegmentSums:
    """The points of one segment held in a fit: their count, mean and centred sums of
    products (the ones `Moments` adds up), updated as a point joins at its end or leaves at
    its start (Welford's updates), and its first and last points. A point is the running sums
    (A_v, A_w, P_v, P_w) since the segment's first point held, which starts at zero."""

    __slots__ = (
        *("seg", "k", "m_av", "m_aw", "m_pv", "m_pw", "first", "last"),
        *("aa", "ww", "minus", "plus", "av_pv", "aw_pw", "minus_p", "plus_p", "total"),
    )

    def __init__(self, seg: int) -> None:
        self.seg = seg
        self.k = 1  # the point before its first sample
        self.m_av = self.m_aw = self.m_pv = self.m_pw = 0.0
        self.aa = self.ww = self.minus = self.plus = 0.0
        self.av_pv = self.aw_pw = self.minus_p = self.plus_p = self.total = 0.0
        self.first = (0.0, 0.0, 0.0, 0.0)
        self.last = (0.0, 0.0, 0.0, 0.0)

    @classmethod
    def of(
        cls, seg: int, a_v: list[float], a_w: list[float], y_v: list[float], y_w: list[float]
    ) -> SegmentSums:
        """The segment of these samples, column by column (sample i is a_v[i], a_w[i], y_v[i],
        y_w[i]), its sums in two passes: the mean first, then the products of the points
        centred on it, so that no large sum is subtracted from another. In columns, not a tuple
        a sample: each pass reads floats from lists, and `fsum` takes a list, with no tuple
        built or generator resumed per point (this runs on the 100 samples of a window at once,
        every 100 samples of a robot in a fault mode)."""
        out = cls(seg)
        p_av, p_aw, p_pv, p_pw = [0.0], [0.0], [0.0], [0.0]  # the points: running sums from 0
        s_av = s_aw = s_pv = s_pw = 0.0
        for i in range(len(a_v)):
            s_av += a_v[i]
            s_aw += a_w[i]
            s_pv += y_v[i]
            s_pw += y_w[i]
            p_av.append(s_av)
            p_aw.append(s_aw)
            p_pv.append(s_pv)
            p_pw.append(s_pw)
        k = out.k = len(p_av)
        out.last = (s_av, s_aw, s_pv, s_pw)
        m_av = out.m_av = math.fsum(p_av) / k
        m_aw = out.m_aw = math.fsum(p_aw) / k
        m_pv = out.m_pv = math.fsum(p_pv) / k
        m_pw = out.m_pw = math.fsum(p_pw) / k
        aa = ww = minus = plus = av_pv = aw_pw = minus_p = plus_p = total = 0.0
        for i in range(k):
            av = p_av[i] - m_av
            aw = p_aw[i] - m_aw
            pv = p_pv[i] - m_pv
            pw = p_pw[i] - m_pw
            dm, dp = av - aw, av + aw
            aa += av * av
            ww += aw * aw
            minus += dm * dm
            plus += dp * dp
            av_pv += av * pv
            aw_pw += aw * pw
            minus_p += dm * (pv - pw)
            plus_p += dp * (pv + pw)
            total += pv * pv + pw * pw
        out.aa, out.ww, out.minus, out.plus = aa, ww, minus, plus
        out.av_pv, out.aw_pw, out.minus_p, out.plus_p, out.total = (
            av_pv, aw_pw, minus_p, plus_p, total
        )  # fmt: skip
        return out

    def join(self, a_v: float, a_w: float, y_v: float, y_w: float) -> None:
        """A sample at the end: the point after it joins."""
        q_av, q_aw, q_pv, q_pw = self.last
        point = self.last = (q_av + a_v, q_aw + a_w, q_pv + y_v, q_pw + y_w)
        k = self.k = self.k + 1
        self._update(point, k, 1.0)

    def leave(self, a_v: float, a_w: float, y_v: float, y_w: float) -> None:
        """The first sample leaves: the point before it goes; the next point is the first."""
        point = self.first
        self.first = (point[0] + a_v, point[1] + a_w, point[2] + y_v, point[3] + y_w)
        k = self.k = self.k - 1
        self._update(point, k, -1.0)

    def _update(self, point: tuple[float, float, float, float], k: int, sign: float) -> None:
        """Welford's update of the mean and of every sum of products for `point` joining
        (sign 1: k counts it) or leaving (sign −1: k no longer counts it): each sum changes by
        the product of the point's deviations from the mean without it and with it."""
        av, aw, pv, pw = point
        if sign > 0.0:  # the deviations from the mean before (o) and after (n) it joins
            o_av, o_aw, o_pv, o_pw = av - self.m_av, aw - self.m_aw, pv - self.m_pv, pw - self.m_pw
            self.m_av += o_av / k
            self.m_aw += o_aw / k
            self.m_pv += o_pv / k
            self.m_pw += o_pw / k
            n_av, n_aw, n_pv, n_pw = av - self.m_av, aw - self.m_aw, pv - self.m_pv, pw - self.m_pw
        else:  # from the mean with it (n) and without it (o), as if it joined again
            n_av, n_aw, n_pv, n_pw = av - self.m_av, aw - self.m_aw, pv - self.m_pv, pw - self.m_pw
            self.m_av -= n_av / k
            self.m_aw -= n_aw / k
            self.m_pv -= n_pv / k
            self.m_pw -= n_pw / k
            o_av, o_aw, o_pv, o_pw = av - self.m_av, aw - self.m_aw, pv - self.m_pv, pw - self.m_pw
        om, op, nm, np_ = o_av - o_aw, o_av + o_aw, n_av - n_aw, n_av + n_aw
        self.aa += sign * (o_av * n_av)
        self.ww += sign * (o_aw * n_aw)
        self.minus += sign * (om * nm)
        self.plus += sign * (op * np_)
        self.av_pv += sign * (o_av * n_pv)
        self.aw_pw += sign * (o_aw * n_pw)
        self.minus_p += sign * (om * (n_pv - n_pw))
        self.plus_p += sign * (op * (n_pv + n_pw))
        self.total += sign * (o_pv * n_pv + o_pw * n_pw)


class Moments:
    """The sums of the centred points' products that the fits need, over every segment: of
    the regressors (A_v, A_w and, for the wheels, A_v ∓ A_w) with themselves and with the
    residuals they explain, and Σ|P − P̄|²."""

    __slots__ = ("aa", "ww", "minus", "plus", "av_pv", "aw_pw", "minus_p", "plus_p", "total")

    def __init__(self) -> None:
        self.aa = self.ww = self.minus = self.plus = 0.0
        self.av_pv = self.aw_pw = self.minus_p = self.plus_p = self.total = 0.0

    def add(self, seg: SegmentSums) -> None:
        """One segment's sums (each centred on its own mean: one intercept per segment and
        channel)."""
        self.aa += seg.aa
        self.ww += seg.ww
        self.minus += seg.minus
        self.plus += seg.plus
        self.av_pv += seg.av_pv
        self.aw_pw += seg.aw_pw
        self.minus_p += seg.minus_p
        self.plus_p += seg.plus_p
        self.total += seg.total
