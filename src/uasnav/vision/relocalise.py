"""Global relocalisation: which landmark, among all of them, a lost vehicle is over.

Two stages, as in image retrieval: (1) a short list by descriptor voting — the frame's strongest
features are matched against one index holding each tile's strongest features, and every
landmark with a descriptor among a feature's near-best neighbours gets a vote (neighbouring
tiles overlap, so the same ground point legitimately appears in several tiles; a plain ratio
test against the second neighbour would discard exactly those); (2) geometric verification of
the short list with the recogniser's full decision rule.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from uasnav.config import FrozenModel
from uasnav.vision.features import Features
from uasnav.vision.recognizer import LandmarkRecognizer
from uasnav.vision.records import Evaluation, Recognition, Timing

logger = logging.getLogger(__name__)


class RelocaliseConfig(FrozenModel):
    index_features_per_tile: int = Field(default=300, ge=16)
    query_features: int = Field(default=600, ge=16)
    neighbours: int = Field(default=6, ge=1, le=32)
    near_best_ratio: float = Field(default=0.85, gt=0.0, le=1.0, description="vote when best/d >= this")
    shortlist: int = Field(default=6, ge=1)


@dataclass(frozen=True)
class Relocalisation:
    """The decision, the short list with its votes, and the time of each stage (s)."""

    evaluation: Evaluation
    shortlist: tuple[str, ...]
    votes: tuple[int, ...]
    retrieval_s: float

    @property
    def recognition(self) -> Recognition | None:
        return self.evaluation.recognition


class Relocaliser:
    """Retrieval index over all of a recogniser's landmarks."""

    def __init__(self, recognizer: LandmarkRecognizer, config: RelocaliseConfig | None = None) -> None:
        self.recognizer = recognizer
        self.config = config = config if config is not None else RelocaliseConfig()
        ids = recognizer.landmark_ids
        descriptors = []
        labels = []
        for index, landmark_id in enumerate(ids):
            strongest = recognizer.references[landmark_id].features.strongest(config.index_features_per_tile)
            descriptors.append(strongest.descriptors)
            labels.append(np.full(len(strongest), index, np.int32))
        self._ids = ids
        self._descriptors = np.concatenate(descriptors) if descriptors else np.zeros((0, 1), np.float32)
        self._labels = np.concatenate(labels) if labels else np.zeros((0,), np.int32)
        kind = recognizer.references[ids[0]].features.kind
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING if kind == "binary" else cv2.NORM_L2)

    def votes(self, features: Features) -> NDArray[np.int64]:
        """Votes ``[L]`` per landmark (in ``recognizer.landmark_ids`` order)."""
        votes = np.zeros(len(self._ids), np.int64)
        query = features.strongest(self.config.query_features)
        if len(query) == 0 or self._descriptors.shape[0] == 0:
            return votes
        knn = self._matcher.knnMatch(query.descriptors, self._descriptors, k=self.config.neighbours)
        for neighbours in knn:
            if not neighbours:
                continue
            best = max(neighbours[0].distance, 1e-6)
            voted = {
                int(self._labels[m.trainIdx])
                for m in neighbours
                if best / max(m.distance, 1e-6) >= self.config.near_best_ratio
            }
            for label in voted:
                votes[label] += 1
        return votes

    def relocalise(
        self, frame_bgr: Any, *, heading_ned_rad: float | None = None, gsd_m: float | None = None
    ) -> Relocalisation:
        """Retrieve a short list for the frame, then verify it (see :meth:`LandmarkRecognizer.evaluate`)."""
        start = time.perf_counter()
        features, features_from_live, reason = self.recognizer.extract(
            frame_bgr, heading_ned_rad=heading_ned_rad
        )
        extracted = time.perf_counter()
        if features is None:
            empty = Evaluation(None, reason, (), Timing(extracted - start, 0.0))
            return Relocalisation(empty, (), (), 0.0)
        votes = self.votes(features)
        order = np.argsort(-votes, kind="stable")[: self.config.shortlist]
        shortlist = tuple(self._ids[i] for i in order)
        retrieved = time.perf_counter()
        if self.recognizer.uses_dense(heading_ned_rad, gsd_m):
            # The short list comes from features; the dense method verifies it.
            prepared, _ = self.recognizer.prepare(frame_bgr, heading_ned_rad=heading_ned_rad, gsd_m=gsd_m)
            assert prepared is not None  # the frame passed the same check above
            recognition, reason, results = self.recognizer.verify(prepared, shortlist)
        else:
            results = tuple(
                self.recognizer.match_one(features, lid, features_from_live=features_from_live)
                for lid in shortlist
            )
            recognition, reason = self.recognizer.decide(
                results, heading_ned_rad=heading_ned_rad, gsd_m=gsd_m
            )
        timing = Timing(extracted - start, time.perf_counter() - extracted)
        evaluation = Evaluation(recognition, reason, results, timing)
        return Relocalisation(
            evaluation, shortlist, tuple(int(votes[i]) for i in order), retrieved - extracted
        )


__all__ = ["Relocalisation", "RelocaliseConfig", "Relocaliser"]
