"""The windowed loss estimator and fault detector, fed with residual samples.

Under a loss of effectiveness γ a sample's along-track residual is −γ·chord and its lateral
residual 0 (controller.core.residual). One sample is useless under sensor noise (σ = 1 mm at
2 mm per tick gives σ_γ ≈ 0.7), so samples are combined:

* Estimation: least squares on the *integrated* residual. Within a segment of consecutive
  excited samples the running sums Q = Σ|chord| and P = Σ(missing motion) satisfy P = γ·Q + noise,
  where the noise of each point is one pose's noise (the sums telescope) instead of a sum of
  many. γ̂ is the pooled slope over the window with one intercept per segment (a segment ends
  at any skipped tick), clamped to [0, 1], with its standard error; while that error is above
  `se_max` (too few samples to tell, e.g. the first ticks under noise) the previous γ̂ is held,
  except after a declared onset, when the converging estimate is what there is to show.
* Detection: for every candidate onset j in the last `span` samples of the current segment, the
  missing motion since j must reach `threshold`·(motion since j) *and* `sigma`·(noise floor) +
  `min_m`. The noise floor is the RMS of the lateral residual, which under the fault model
  carries no signal but has the same noise as a telescoped along-track sum. Noise-free, one
  faulty sample is evidence; with σ = 1 mm it takes as many samples as the fault needs to stand
  out. The caller confirms the evidence over consecutive ticks, and `fit_since` gives the
  statistics of the fit since a located onset, on which a declaration must stand.

This module knows nothing of robots, modes, messages, geometry or time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.core.fifo import Fifo
from controller.core.onset import hinge_onset
from controller.core.segment import LeastPoints, Point, Sample, Segment


@dataclass(frozen=True, slots=True)
class Fit:
    """A loss fitted on some of the window's samples."""

    slope: float  # the loss
    se: float  # its standard error, from the fit's own residuals (inf: too few points)
    samples: int
    dof: int  # the degrees of freedom `se` is estimated with


class LossEstimator:
    """Windowed estimate of the translation loss γ and the evidence that a fault began.

    Feed it excited samples with `add`, call `gap` whenever a tick is skipped (not excited, lost
    state, unknown command), `restart` at a declared onset, `reset` for a new plant session.
    Cost per sample: O(1) for the estimate (running sums, rebuilt every `window` samples so
    rounding cannot accumulate, and kept as the samples arrive: done at once, a rebuild made
    the core's slowest ticks), O(span) for the evidence.
    """

    __slots__ = (
        "_window",
        "_se_max",
        "_gated",
        "_span",
        "_threshold",
        "_sigma",
        "_min_m",
        "_noise_ticks",
        "_warmup",
        "_samples",
        "_segments",
        "_fresh",
        "_sqq",
        "_sqp",
        "_spp",
        "_points",
        "_nseg",
        "_since_rebuild",
        "_prefix",
        "_pmin",
        "_seg",
        "_cur",
        "_cur_fresh",
        "_open",
        "_sign",
        "_cy",
        "_ca",
        "_count",
        "_noise_sq",
        "_noise_n",
        "gamma",
        "slope",
        "se",
        "since_restart",
        "candidate",
        "candidate_run",
        "onset",
    )

    def __init__(
        self,
        *,
        window: int,
        span: int,
        threshold: float,
        sigma: float,
        min_m: float,
        noise_ticks: int,
        warmup: int,
        se_max: float = math.inf,
    ) -> None:
        self._window = window
        self._se_max = se_max
        self._span = span
        self._threshold = threshold
        self._sigma = sigma
        self._min_m = min_m
        self._noise_ticks = noise_ticks
        self._warmup = warmup
        self._clear()

    def _clear(self) -> None:
        self._samples: Fifo[Sample] = Fifo()  # oldest first
        self._segments: dict[int, Segment] = {}
        self._fresh: dict[int, Segment] = {}  # over the samples since the last rebuild
        self._zero_totals()
        self._since_rebuild = 0
        # running sums of the current segment before each of its last `window` samples
        self._prefix: Fifo[Point] = Fifo(maxlen=self._window + 1)
        self._pmin = LeastPoints()  # the least P of the last `span` points
        self._seg = 0
        # The current segment's entries in `_segments` and `_fresh` (a placeholder until one opens)
        self._cur = Segment()
        self._cur_fresh: Segment | None = None
        self._open = False
        self._sign = 0.0
        self._cy = 0.0
        self._ca = 0.0
        self._count = 0
        self._noise_sq = 0.0
        self._noise_n = 0
        self._gated = True
        self.gamma = 0.0  # the estimate: clamped, held while not excited or not credible
        self.slope = 0.0  # the latest least-squares slope, unclamped, whatever its error
        self.se = math.inf  # the slope's standard error
        self.since_restart = 0  # samples in the window since the last restart
        self.candidate = False  # the last sample carried fault evidence
        self.candidate_run = 0  # consecutive samples that did
        self.onset = -1  # sample index where the evidence starts (see locate_onset)

    @property
    def count(self) -> int:
        """Samples added since the last reset (the next sample's index)."""
        return self._count

    @property
    def window_len(self) -> int:
        return len(self._samples)

    @property
    def noise_floor_m(self) -> float:
        """RMS lateral residual: the noise of a telescoped along-track sum, m."""
        return math.sqrt(self._noise_sq)

    @property
    def armed(self) -> bool:
        """Enough samples to know the noise floor: detection may fire."""
        return self._noise_n >= self._warmup

    def evidence_held(self, ticks: int) -> bool:
        """The detector is armed and the last `ticks` samples all carried fault evidence."""
        return self.armed and self.candidate_run >= ticks

    def reset(self) -> None:
        """Forget everything (a new plant session)."""
        self._clear()

    def gap(self) -> None:
        """A tick was skipped: the next sample starts a new segment."""
        self._open = False

    def locate_onset(self) -> int:
        """The sample index where the current segment's motion deficit bends upward most
        clearly (controller.core.onset), or the last evidence's onset when it cannot tell."""
        found = hinge_onset([(p.cy, p.ca, p.idx) for p in self._prefix.items()], self._span)
        return self.onset if found is None else found

    def fit_since(self, onset: int) -> Fit:
        """The loss fitted on the window's samples from index `onset` on (slope, standard error,
        samples, degrees of freedom), exactly as `restart(onset)` would estimate it, without
        changing anything: the statistics a detection must stand on before it is declared."""
        segments: dict[int, Segment] = {}
        n = 0
        for sample in self._samples.items():
            if sample.idx < onset:
                continue
            seg = segments.get(sample.seg)
            if seg is None:
                seg = segments[sample.seg] = Segment()
            seg.push(sample.d, sample.y)
            n += 1
        sqq = sqp = spp = 0.0
        points = 0
        for seg in segments.values():
            sqq, sqp, spp = sqq + seg.cqq, sqp + seg.cqp, spp + seg.cpp
            points += seg.n
        if sqq <= 1e-300:
            return Fit(0.0, math.inf, n, 0)
        slope = sqp / sqq
        dof = points - len(segments) - 1
        se = math.sqrt(max(spp - slope * sqp, 0.0) / dof / sqq) if dof > 0 else math.inf
        return Fit(slope, se, n, max(dof, 0))

    def restart(self, onset: int) -> None:
        """Keep only samples from index `onset` on, so γ̂ describes the fault alone."""
        while self._samples and self._samples.first().idx < onset:
            self._drop_oldest()
        self.since_restart = len(self._samples)
        self.candidate_run = 0
        self._gated = False  # a converging estimate of a declared fault is shown as it is
        self._estimate()

    def regate(self) -> None:
        """Back to healthy watching (a fault cleared): γ̂ updates only when credible again."""
        self._gated = True
        self.candidate_run = 0

    def add(self, chord_m: float, along_m: float, lateral_m: float) -> None:
        """One excited sample (chord ≠ 0)."""
        sign = 1.0 if chord_m > 0.0 else -1.0
        d = abs(chord_m)
        y = -along_m * sign  # motion missing in the direction of travel
        idx = self._count
        self._count += 1
        if not self._open or sign != self._sign:
            self._seg += 1
            self._open = True
            self._sign = sign
            self._cy = self._ca = 0.0
            self._prefix.clear()
            self._pmin.clear()
            self._push_prefix(0.0, 0.0, idx)
            self._cur = self._segments[self._seg] = Segment()
            self._cur_fresh = None
            self._points += 1
            self._nseg += 1
        self._update(self._cur, d, y, push=True)
        self._samples.append(Sample(d, y, self._seg, idx))
        fresh = self._cur_fresh
        if fresh is None:
            fresh = self._cur_fresh = self._fresh[self._seg] = Segment()
        fresh.push(d, y)
        self.since_restart += 1
        while len(self._samples) > self._window:
            self._drop_oldest()
        self._cy += y
        self._ca += d
        # noise floor: running mean of lateral² for the first samples, then an EWMA
        self._noise_n += 1
        weight = 1.0 / min(self._noise_n, self._noise_ticks)
        self._noise_sq += weight * (lateral_m * lateral_m - self._noise_sq)
        self._detect(idx)
        self._push_prefix(self._cy, self._ca, idx + 1)
        self._since_rebuild += 1
        if self._since_rebuild >= self._window:
            self._rebuild()
        self._estimate()

    def _zero_totals(self) -> None:
        # Σ over the segments of their centred qq, qp, pp; points; segments (unboxed, compiled)
        self._sqq = self._sqp = self._spp = 0.0
        self._points = self._nseg = 0

    def _update(self, seg: Segment, d: float, y: float, *, push: bool) -> None:
        self._sqq -= seg.cqq
        self._sqp -= seg.cqp
        self._spp -= seg.cpp
        if push:
            seg.push(d, y)
            self._points += 1
        else:
            seg.pop(d, y)
            self._points -= 1
        self._sqq += seg.cqq
        self._sqp += seg.cqp
        self._spp += seg.cpp

    def _drop_oldest(self) -> None:
        oldest = self._samples.popleft()
        seg = self._segments[oldest.seg]
        self._update(seg, oldest.d, oldest.y, push=False)
        if seg.samples == 0:  # only its last point is left: no information
            del self._segments[oldest.seg]
            self._points -= 1
            self._nseg -= 1
            if oldest.seg == self._seg:
                self._open = False
        self.since_restart = min(self.since_restart, len(self._samples))

    def _rebuild(self) -> None:
        """The running sums from the samples, each segment from (0, 0): `_fresh` has them (same
        pushes, same order) unless a restart dropped some of the samples since the last one."""
        fresh, self._fresh = self._fresh, {}
        if len(self._samples) != self._since_rebuild:
            fresh = {}
            for sample in self._samples.items():
                seg = fresh.get(sample.seg)
                if seg is None:
                    seg = fresh[sample.seg] = Segment()
                seg.push(sample.d, sample.y)
        self._since_rebuild = 0
        self._segments = fresh
        self._cur, self._cur_fresh = fresh[self._seg], None  # it holds the sample just added
        self._zero_totals()
        for seg in fresh.values():
            self._sqq += seg.cqq
            self._sqp += seg.cqp
            self._spp += seg.cpp
            self._points += seg.n
            self._nseg += 1

    def _push_prefix(self, cy: float, ca: float, idx: int) -> None:
        point = Point(cy, ca, idx)
        self._prefix.append(point)
        self._pmin.push(point)

    def _detect(self, idx: int) -> None:
        found = False
        least = self._pmin.least(idx - self._span)
        need = self._sigma * math.sqrt(self._noise_sq) + self._min_m
        cy, ca = self._cy, self._ca
        # The evidence needs cy − P_j ≥ need for some j: most ticks fail already on the least P.
        if self._noise_n >= self._warmup and least is not None and cy - least.cy >= need:
            th = self._threshold
            for point in self._prefix.newest(self._span + 1):
                s = cy - point.cy
                if s >= need and s >= th * (ca - point.ca):
                    found = True
                    self.onset = point.idx
                    break
        self.candidate = found
        self.candidate_run = self.candidate_run + 1 if found else 0

    def _estimate(self) -> None:
        sqq, sqp, spp, points, segments = self._sqq, self._sqp, self._spp, self._points, self._nseg
        if sqq <= 1e-300 or not self._samples:
            return  # nothing to fit: hold
        slope = self.slope = sqp / sqq
        dof = points - segments - 1
        if dof > 0:
            self.se = math.sqrt(max(spp - slope * sqp, 0.0) / dof / sqq)
        else:
            self.se = math.inf
        if self.se <= self._se_max or not self._gated:
            self.gamma = min(max(slope, 0.0), 1.0)
