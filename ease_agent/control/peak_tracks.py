"""Every spot the error map shows, tracked, so that another person's error is claimed by their own
track and not taken for the target's.

The focus steering's Kalman track (`TargetFilter`) is given one measurement a frame, the error
map's strongest cell. In the twin's hard scenario two passers-by dressed like the target cross
between the robot and them: nearer, they err more, and the strongest cell moves onto them a cell
or two at a time, each step within the track's gate (docs/control.md, "Where the sessions are
lost": the track was on another person in about half the frames). Colours cannot tell them
apart; where they move can. Here every local maximum of the error map that stands out (a peak)
is a measurement, and each peak goes to one track by a global nearest-neighbour assignment
(the Hungarian method on each track's negative log-likelihood of it, within its gate): the
target's track and one constant-velocity track per other spot. A passer-by's peak then belongs to
the passer-by's track, whose prediction it keeps matching, and the target's track coasts on its
own motion while they are hidden instead of being dragged along.

A lost target track restarts on the strongest peak no other track claims; only after `claim_after` frames
without a measurement (counted from its last one, so the frames before it was called lost count
too; longer than a passer-by takes to cross) may it take a claimed one,
whose track is then dropped: a track that started on a spurious first focus leaves the person
to an "other" track, and this hands the person back. Nothing here reads a label: the peaks are the
predictor's own error, the tracks the same filter the target's is.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import torch
import torch.nn.functional as F
from scipy.optimize import linear_sum_assignment

from ease_agent.control.target_filter import TargetFilter, TargetFilterConfig
from ease_agent.perception.error_map import Attention, attention, cell_centre

#: A cost for an assignment outside a gate: never taken (the pairs above the gate are dropped).
_OUTSIDE = 1e9


@dataclass(frozen=True)
class PeakTracksConfig:
    #: A peak is a cell that errs most within this many cells of it (1: its 3 x 3 block): one
    #: person spans a few cells of the stride-16 map and should give one peak.
    neighbourhood: int = 1
    #: The strongest this many peaks of a frame are measurements.
    most_peaks: int = 4
    #: A peak's alpha must be at least this many times the uniform 1/cells to count (the target
    #: track's own `focused_peak_ratio` for being focused, by default).
    peak_ratio: float = 3.0
    #: Frames since the target track's last measurement (its `lost_after` included) before, lost, it
    #: may take a claimed peak when no unclaimed one is there.
    claim_after: int = 45

    def __post_init__(self) -> None:
        if self.neighbourhood < 1 or self.most_peaks < 1:
            raise ValueError("neighbourhood and most_peaks count cells and peaks, at least 1 each")
        if self.claim_after < 0:
            raise ValueError(f"claim_after counts frames, at least 0, got {self.claim_after}")

    @property
    def identity(self) -> str:
        """What an evaluation's record names for these tracks: "peaks" by default, the options
        spelled out otherwise."""
        if self == PeakTracksConfig():
            return "peaks"
        return (f"peaks/n{self.neighbourhood}k{self.most_peaks}r{self.peak_ratio:g}"
                f"c{self.claim_after}")


def peaks_of(error: torch.Tensor, width: int, height: int, tau: float,
             config: PeakTracksConfig) -> list[Attention]:
    """The local maxima of `error` (a cell grid) that stand out, strongest first, each as the
    focus its track is given: its cell and centre, and the attention with every cell capped at
    its error (how far it stands out were it the strongest; `TargetFilter.is_focused`). A weaker
    peak is judged as `controller.within_gate` judges the gate's strongest: the cells erring more
    count as erring as much as it, so a second person is a peak beside a first who errs more,
    while a view where many cells err as much makes no peak of any. The list ends at the first
    that does not stand out."""
    rows, cols = error.shape
    size = 2 * config.neighbourhood + 1
    local = F.max_pool2d(error.reshape(1, 1, rows, cols), size, stride=1, padding=config.neighbourhood)[0, 0]
    cells = torch.nonzero(error >= local).tolist()
    cells.sort(key=lambda rc: -float(error[rc[0], rc[1]]))
    peaks: list[Attention] = []
    for r, c in cells:
        # The capped map's attention; its own argmax is any of the cells at the cap, so the
        # peak's cell and centre are set here.
        alpha = attention(torch.minimum(error, error[r, c]), width, height, tau).alpha
        if float(alpha[r, c]) * alpha.numel() < config.peak_ratio:
            break  # a weaker one stands out less still (more cells reach its value)
        peaks.append(Attention(alpha, (r, c), cell_centre(r, c, rows, cols, width, height)))
        if len(peaks) == config.most_peaks:
            break
    return peaks


class PeakTracks:
    """The other spots' tracks beside the target's, and which peak is the target's this frame."""

    def __init__(self, width: int, height: int, filter_config: TargetFilterConfig,
                 config: PeakTracksConfig | None = None) -> None:
        self.width, self.height = width, height
        self.config = config or PeakTracksConfig()
        # The other tracks start on their first peak (a track waiting to be confirmed would be
        # unstarted, never lost and never dropped), take nothing over and, lost, are dropped.
        self.filter_config = replace(filter_config, confirm_after=1, takeover_after=0)
        self.others: list[TargetFilter] = []
        self.claimed = 0  # claimed peaks a lost target took (each dropped a track)

    def reset(self) -> None:
        self.others, self.claimed = [], 0

    def camera_panned(self, column_after: Callable[[float], float]) -> None:
        """The camera turned: every other track moves as the target's does (`TargetFilter`)."""
        for other in self.others:
            other.camera_panned(column_after)

    def target_focus(self, error: torch.Tensor, tau: float, target: TargetFilter) -> Attention | None:
        """This frame's measurement for the target track, from `error` (the focus's error map
        over cells, its softmax temperature `tau`): its assigned peak, or when the track is not
        kept the strongest unclaimed one (a claimed one after `claim_after` frames unmeasured); None
        when it gets none (it coasts).
        Updates the other tracks with theirs, starts one on each peak left over and drops the
        lost ones."""
        peaks = peaks_of(error, self.width, self.height, tau, self.config)
        kept = target.kept  # before the updates below
        tracks = ([target] if kept else []) + self.others
        owner = self._assigned(tracks, peaks)  # peak index -> track index
        mine: int | None = None
        if kept:
            mine = next((p for p, t in owner.items() if t == 0), None)
        else:
            free = [p for p in range(len(peaks)) if p not in owner]
            if free:
                mine = free[0]  # strongest first
            elif peaks and (not target.started or target.missed >= self.config.claim_after):
                mine = 0  # the strongest, taken from its track
                self.claimed += 1
        for index, other in enumerate(self.others):
            track = index + kept
            taken = next((p for p, t in owner.items() if t == track and p != mine), None)
            other.update(peaks[taken].point if taken is not None else None,
                         peaks[taken].alpha if taken is not None else None)
        others = [o for i, o in enumerate(self.others) if not self._gave_up(o, i + kept, owner, mine)]
        for p, peak in enumerate(peaks):
            if p not in owner and p != mine:
                track = TargetFilter(self.width, self.height, self.filter_config)
                track.update(peak.point, peak.alpha)
                others.append(track)
        self.others = others
        if mine is None:
            return None
        return peaks[mine]

    @staticmethod
    def _gave_up(other: TargetFilter, track: int, owner: dict[int, int], mine: int | None) -> bool:
        """Whether an other track is dropped: lost, or its peak went to the target."""
        return other.lost or (mine is not None and owner.get(mine) == track)

    @staticmethod
    def _assigned(tracks: list[TargetFilter], peaks: list[Attention]) -> dict[int, int]:
        """Each peak's track (peak index -> track index) by the least total negative
        log-likelihood (twice it, less a constant: the squared Mahalanobis distance plus ln det of
        the track's spread), only within each track's gate. The distance alone favours a track
        that has coasted, whose spread is wide: it would take the kept target's own peak."""
        if not tracks or not peaks:
            return {}
        points = np.array([p.point for p in peaks])
        distances = np.array([t.predicted_distances(points) for t in tracks])
        spreads = np.array([[t.predicted_log_spread()] for t in tracks])
        gates = np.array([[t.config.gate] for t in tracks])
        cost = np.where(distances <= gates, distances + spreads, _OUTSIDE)
        rows, cols = linear_sum_assignment(cost)
        return {int(p): int(t) for t, p in zip(rows, cols, strict=True) if cost[t, p] < _OUTSIDE}
