"""Which of a frame's link poses the chain refuses: the checks a lasting flip cannot pass.

A link's yaw rate alone cannot refuse a flip that lasts: after pi / max_yaw_rate any yaw is
plausible again. What a flipped (or otherwise wrong) link cannot match is its neighbours:

- geometry: joint j joins link j's front end and link j+1's back end, so both links' poses
  imply where the joint is, p_j = r_j + l_j e(beta_j) = r_{j+1} - l_{j+1} e(beta_{j+1})
  (swimmer_model/doc/model.md, l the joint offsets). A link turned by pi about its centre
  puts its end 2 l away; the two may differ by at most GAP_FRACTION of the shorter offset;
- the joint's limits (plus JOINT_TOLERANCE for servo overshoot and fit);
- the joint's rate: since the joint was last measured it may have moved by at most its
  max_rate (the servo's) times the time since, plus JOINT_RATE_TOLERANCE (two links each
  off by what the checks above allow can add up to twice that in their joint).

A joint that passes all three confirms its two links. Of a joint that fails, the link blamed
is the one its other joint does not confirm, else the one in more failed joints (a middle
link off fails both of its joints), else the one that moved more since its last accepted yaw
(a flipped link moved by about pi), or the one without a history.
A link with neighbours in the chain but none measured in this frame (they are missing or
moved implausibly) has only its own history: it may have turned at most LONE_TURN since its
last accepted yaw, whatever time has passed, so a flip is never re-acquired alone.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from swimmer_model.physics.se2 import wrap

JOINT_TOLERANCE = 0.3  # [rad] a joint may read beyond its limit (servo overshoot, fit)
JOINT_RATE_TOLERANCE = 0.15  # [rad] a joint may move beyond its max_rate (noise, fit)
GAP_FRACTION = 0.25  # of the shorter joint offset: how far apart both links may put a joint
LONE_TURN = GAP_FRACTION  # [rad] the most a link checked by no neighbour may have turned
#                          (turned by that about its centre, its joint moves by that part
#                          of its offset: what the joint check allows)


@dataclass(frozen=True)
class LinkCandidate:
    """A link's measured pose this frame, yaw on its continuous branch, and how far [rad]
    it turned from the accepted yaw it was judged against (inf without a history)."""

    x: float
    y: float
    yaw: float
    moved: float


JointHistory = dict[int, tuple[float, float]]
"""Per joint, its angle [rad] and the time [s] of the last frame that measured it."""


class ChainCheck:
    """The chain's limits (lower, upper per joint [rad]), joint offsets l [m] (None: no
    geometry check) and joint max rates [rad/s] (None: no rate check)."""

    def __init__(
        self,
        lower: np.ndarray,
        upper: np.ndarray,
        offsets: np.ndarray | None = None,
        max_rates: np.ndarray | None = None,
    ) -> None:
        self.n_links = lower.size + 1
        self.lower, self.upper = lower, upper
        self.max_rates = None if max_rates is None else np.asarray(max_rates, dtype=float)
        self.offsets = None if offsets is None else np.asarray(offsets, dtype=float)
        if self.offsets is not None and self.offsets.shape != (self.n_links,):
            raise ValueError(f'{self.offsets.size} joint offsets for {self.n_links} links')

    def refused(
        self, candidates: dict[int, LinkCandidate], joints: JointHistory, time: float
    ) -> set[int]:
        """The links of `candidates` (link -> its candidate) to refuse in the frame at
        `time` [s], given the joints' last measured angles."""
        failed = [
            j
            for j in range(self.n_links - 1)
            if j in candidates and j + 1 in candidates
            if not self._joint_holds(j, candidates[j], candidates[j + 1])
            or not self._joint_rate_holds(j, candidates[j], candidates[j + 1], joints, time)
        ]
        confirmed = {
            link
            for j in range(self.n_links - 1)
            if j in candidates and j + 1 in candidates and j not in failed
            for link in (j, j + 1)
        }
        failures = Counter(link for j in failed for link in (j, j + 1))
        blamed: set[int] = set()
        for j in failed:
            pair = (j, j + 1)
            suspects = [link for link in pair if link not in confirmed]
            if len(suspects) != 1:
                suspects = _most(pair, [failures[link] for link in pair])
            if len(suspects) != 1:
                suspects = _most(pair, [candidates[link].moved for link in pair])
            blamed.update(suspects)
        for link, candidate in candidates.items():
            # A link first seen alone (moved inf) has nothing to differ from: taken.
            if self._alone(link, candidates) and LONE_TURN < candidate.moved < math.inf:
                blamed.add(link)
        return blamed

    def _alone(self, link: int, candidates: dict[int, LinkCandidate]) -> bool:
        """Whether the link has neighbours in the chain but none measured this frame."""
        neighbours = [k for k in (link - 1, link + 1) if 0 <= k < self.n_links]
        return bool(neighbours) and not any(k in candidates for k in neighbours)

    def _joint_rate_holds(
        self, j: int, back: LinkCandidate, front: LinkCandidate, joints: JointHistory, time: float
    ) -> bool:
        if self.max_rates is None or j not in joints:
            return True
        angle, then = joints[j]
        reach = self.max_rates[j] * (time - then) + JOINT_RATE_TOLERANCE
        return abs(wrap(front.yaw - back.yaw - angle)) <= reach

    def _joint_holds(self, j: int, back: LinkCandidate, front: LinkCandidate) -> bool:
        angle = wrap(front.yaw - back.yaw)
        if not self.lower[j] - JOINT_TOLERANCE <= angle <= self.upper[j] + JOINT_TOLERANCE:
            return False
        if self.offsets is None:
            return True
        l_back, l_front = self.offsets[j], self.offsets[j + 1]
        gap_x = back.x + l_back * math.cos(back.yaw) - front.x + l_front * math.cos(front.yaw)
        gap_y = back.y + l_back * math.sin(back.yaw) - front.y + l_front * math.sin(front.yaw)
        return math.hypot(gap_x, gap_y) <= GAP_FRACTION * min(l_back, l_front)


def _most(pair: tuple[int, int], scores: list[float]) -> list[int]:
    """The links of the pair with the higher score (both when equal)."""
    return [link for link, score in zip(pair, scores, strict=True) if score >= max(scores)]
