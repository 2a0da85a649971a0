"""Multimodal object selection (paper, Algorithm 1): words give candidates, gaze picks one.

1. Candidates: the detector's boxes for the object's name (all instances when no
   name is given: gaze alone).
2. Each candidate is scored by the gaze heatmap's mass inside it (its mask; the
   box mass, as the paper computes it, is reported too).
3. The best is the object, joined with touching pieces that lie on its class's fitted
   surface (segmentation splits objects where their colour changes). With a part: the part's region on that object; the
   robot may grasp the part (holder robot) or the object minus the part (holder
   human), as masks, with boxes too.

A flat or missing heatmap falls back to the words alone (the best detector
score), flagged; no candidate is a defined outcome with the reason. A word that
names no class the robot knows ("the duck") leaves every instance a candidate
(or those its colour and size words fit) and gaze chooses, said in the reason;
the object's class stays unknown. A known word with nothing of its class in view ("the
wooden hammer" for a mallet) takes the object looked at most when it is like none the robot
knows (the detector's `novel`), never a known one; else it fails as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handover_drake.messages import (
    Candidate,
    ParsedCommand,
    Selection,
    shared_when_copied,
)
from handover_drake.perception.detector import CatalogDetector
from handover_drake.perception.gaze import is_flat, mass_in_box
from handover_drake.perception.parts import complete_instance, locate_part
from handover_drake.perception.segmentation import Segmentation, grown, mask_box
from handover_drake.perception.template_fit import MAX_FIT_ERROR_M

MASK_MARGIN_PX = 3     # gaze near the object's outline still counts for it
TRACK_MIN_M = 0.05     # an object moved by a failed try is looked for this far from where it was, or its own size


@shared_when_copied
@dataclass(frozen=True)
class LastSeen:
    """Where an earlier look at this request had its object: its finite points (W, N x 3) and class."""

    points_W: np.ndarray
    label: str | None

    @classmethod
    def of(cls, selection: Selection, segmentation: Segmentation) -> LastSeen | None:
        """What a selection saw of its object in the frame it was made on (None: it found none)."""
        if not selection.ok or selection.object_mask is None:
            return None
        points = segmentation.points_W[selection.object_mask]
        return cls(points[np.all(np.isfinite(points), axis=1)], selection.object_label)


@dataclass(frozen=True)
class _GazeOnly:
    """Why only gaze may choose among a pool (`note`), what fails without gaze (`blind`), and whether the one
    it chooses must be like none the robot knows (`novel_only`)."""

    note: str
    blind: str
    novel_only: bool = False


def select_object(segmentation: Segmentation, heatmap: np.ndarray | None, command: ParsedCommand,
                  detector: CatalogDetector, descriptions: list[dict] | None = None,
                  last_seen: LastSeen | None = None) -> Selection:
    """Algorithm 1 on one latched frame, stage by stage: the words' candidates, their gaze, the choice, the
    object completed, its part. `last_seen`: where an earlier look at the same request had the object (a look
    after a failed try, which may have pushed it over)."""
    instances = segmentation.instances
    if not instances:
        return Selection(False, segmentation.reason or "no objects found on the table")
    descriptions = descriptions if descriptions is not None else detector.describe(segmentation)
    pooled = _candidate_pool(segmentation, command, detector, descriptions, last_seen)
    if isinstance(pooled, Selection):
        return pooled
    pool, by_gaze, flags = pooled
    gaze_ok = heatmap is not None and not is_flat(heatmap)
    candidates = _scored(instances, pool, heatmap if gaze_ok else None)
    chosen = _choose(candidates, command, by_gaze, gaze_ok, flags)
    if isinstance(chosen, Selection):
        return chosen
    best, reason = chosen
    if by_gaze is not None and by_gaze.novel_only and not descriptions[best.instance].get("novel"):
        return Selection(False, f"no {command.object!r} in view", candidates=tuple(candidates), used_words=True)
    if not command.object and best.label is None:
        flags.append("the chosen object is like none the robot knows: no class, no template")
    instance, fit, shape_class = _completed(segmentation, best, descriptions, detector.catalog, flags)
    selection = dict(ok=True, reason=reason, object_label=best.label, object_instance=best.instance,
                     object_mask=instance.mask, object_box=instance.box, candidates=tuple(candidates),
                     used_gaze=gaze_ok, used_words=bool(command.object), allowed_mask=instance.mask,
                     allowed_box=instance.box, object_fit=fit, shape_class=shape_class)
    if command.part:
        selection.update(_part_selection(instance, segmentation, best.label, command, fit, detector.catalog,
                                         reason, flags))
    return Selection(flags=tuple(flags), **selection)


def _candidate_pool(segmentation: Segmentation, command: ParsedCommand, detector: CatalogDetector,
                    descriptions: list[dict], last_seen: LastSeen | None = None):
    """Stage 1, the words: ([(instance, label, detector score)], `_GazeOnly` or None, flags), or the Selection that
    fails when a known word finds nothing."""
    instances = segmentation.instances
    if command.object and not detector.knows(command.object):
        # A word no known class answers to ("the duck"): gaze chooses among every instance, or among those
        # its colour and size words fit; the object's class stays unknown (no template, no synonyms).
        noun = detector.parse_query(command.object).noun
        modifiers = detector.modifiers(command.object)
        detections = detector.detect(segmentation, modifiers, descriptions) if modifiers else []
        pool = ([(d.instance, None, d.score) for d in detections] if detections
                else [(inst.index, None, 1.0) for inst in instances])
        note = f"no known object is called {noun!r}: chose by gaze"
        return pool, _GazeOnly(note, f"no known object is called {noun!r} and no gaze to choose by"), [note]
    if command.object:
        detections = detector.detect(segmentation, command.object, descriptions)
        if detections:
            return [(d.instance, d.label, d.score) for d in detections], None, []
        # A look after a failed try: the try may have knocked the object over into a pose, or against a
        # neighbour, the detector does not recognise. Gaze chooses among what lies where the last look had it.
        near = _near(instances, last_seen) if last_seen is not None and last_seen.label is not None else []
        if near:
            note = (f"no {command.object!r} recognised on this look: took the object where the last look had it "
                    "(moved by the failed try)")
            return [(i, last_seen.label, 1.0) for i in near], _GazeOnly(note, f"no {command.object!r} in view"), [note]
        # A known word with nothing of its class in view ("the wooden hammer" for a mallet the robot has never
        # seen): the object looked at most, if it is like none the robot knows; never a known one.
        if not any(d.get("novel") for d in descriptions):
            return Selection(False, f"no {command.object!r} in view", used_words=True)
        note = f"no {command.object!r} in view: chose the object looked at, like none the robot knows"
        return ([(inst.index, None, 1.0) for inst in instances], _GazeOnly(note, f"no {command.object!r} in view", True),
                [note])
    # Gaze alone ("that one"): each instance keeps its likeliest class unless it is like none the robot knows.
    pool = [(inst.index, None if d.get("novel") else _likeliest(d), 1.0) for inst, d in zip(instances, descriptions)]
    return pool, None, ["no object named: gaze alone"]


def _near(instances, last_seen: LastSeen) -> list[int]:
    """The instances whose points' median lies within the last-seen object's reach of where it was: its own size
    (the 90th percentile of its points' distances from their median), at least `TRACK_MIN_M`."""
    points = last_seen.points_W
    if not len(points):
        return []
    centre = np.median(points, axis=0)
    reach = max(TRACK_MIN_M, float(np.percentile(np.linalg.norm(points - centre, axis=1), 90)))
    return [inst.index for inst in instances
            if len(inst.points_W) and np.linalg.norm(np.median(inst.points_W, axis=0) - centre) <= reach]


def _scored(instances, pool, heatmap: np.ndarray | None) -> list[Candidate]:
    """Stage 2: each candidate's gaze mass in its mask (and in its box, as the paper computes it); 0 with no gaze."""
    candidates = []
    for index, label, score in pool:
        instance = instances[index]
        mass = float(heatmap[grown(instance.mask, MASK_MARGIN_PX)].sum()) if heatmap is not None else 0.0
        box_mass = mass_in_box(heatmap, instance.box) if heatmap is not None else 0.0
        candidates.append(Candidate(index, instance.box, label, float(score), mass, box_mass))
    return candidates


def _choose(candidates: list[Candidate], command: ParsedCommand, by_gaze: _GazeOnly | None, gaze_ok: bool,
            flags: list):
    """Stage 3: (the best candidate, the reason), most gaze first, else the words alone; or the Selection that
    fails when neither gaze nor a known word can choose (`by_gaze`: when only gaze may choose)."""
    if gaze_ok:
        best = max(candidates, key=lambda c: (c.gaze_mass, c.detector_score))
        reason = f"most gaze ({best.gaze_mass:.2f} of the heatmap) among {len(candidates)} candidate(s)"
        if by_gaze is not None:
            reason += f"; {by_gaze.note}"
        return best, reason
    if not command.object:
        return Selection(False, "no object named and no gaze: nothing to choose by",
                         candidates=tuple(candidates), flags=tuple(flags + ["heatmap flat"]))
    if by_gaze is not None:
        return Selection(False, by_gaze.blind, candidates=tuple(candidates), flags=tuple(flags + ["heatmap flat"]),
                         used_words=True)
    best = max(candidates, key=lambda c: c.detector_score)
    flags.append("heatmap flat: words alone")
    return best, f"best detector score ({best.detector_score:.2f}); no gaze to choose by"


def _completed(segmentation: Segmentation, best: Candidate, descriptions: list[dict], catalog, flags: list):
    """Stage 4: (the object joined with touching pieces on its class's surface, the template fit, the shape
    class). An object of no known class is completed by the shape of the known class it looks likeliest to be
    when that shape fits its points within `MAX_FIT_ERROR_M`; it stays unnamed."""
    instances = segmentation.instances
    shape = best.label or _likeliest(descriptions[best.instance])
    instance, joined, fit = complete_instance(instances[best.instance], segmentation, shape, catalog=catalog)
    shape_class = None
    if best.label is None and fit is not None and fit.error_m <= MAX_FIT_ERROR_M:
        shape_class = shape
        flags.append(f"completed by the shape of the known {shape.replace('_', ' ')}")
    elif best.label is None:
        instance, joined, fit = instances[best.instance], (), None
    if joined:
        flags.append(f"joined {len(joined)} touching piece(s) on the {shape}'s surface")
    return instance, fit, shape_class


def _part_selection(instance, segmentation: Segmentation, label: str | None, command: ParsedCommand, fit, catalog,
                    reason: str, flags: list) -> dict:
    """Stage 5: the stated part's region and what is left to the robot (the part, holder robot; the rest,
    holder human); the whole object with a note when the part cannot be found."""
    region = locate_part(instance, segmentation.table, label, command.part, fit, catalog)
    if region.mask is None:
        flags.append(f"part not found: {region.reason}")
        return {"reason": reason + f"; {region.reason}, so the whole object is allowed"}
    holder = command.holder or "robot"
    part_mask = region.mask & instance.mask
    allowed = part_mask if holder == "robot" else instance.mask & ~part_mask
    if not allowed.any():
        flags.append("nothing left to grasp outside the person's part")
    return dict(part=region.part, part_mask=part_mask, part_box=region.box, holder=holder, allowed_mask=allowed,
                allowed_box=mask_box(allowed) if allowed.any() else None)


def _likeliest(description: dict) -> str | None:
    """The detector's likeliest class for an instance (None: it has no class probabilities)."""
    probabilities = description.get("probabilities") or {}
    return max(probabilities, key=probabilities.get) if probabilities else None
