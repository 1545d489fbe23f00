"""The room's shared state and its rules: the empty state, an update checked field by field
(``validate_update``: a bad one is refused with what is wrong, and the state is unchanged), the
merge of an update into the state (``merge_update``: the same in every store) and the difference
a follower has not seen yet (``delta``).

The state: current slide (id, indices, fragment), pace (lecturer- or student-paced), per demo its
parameters (the soloed term is the `view` parameter) and page state (`ui`: comparison shown, the
probed pixel), and per demo its plot pins; each demo and pin set with the version it last changed;
the hand-in the lecturer shows to the room (`shown`: its BRDF's text and values, or None).
"""
from __future__ import annotations

import copy
import json
from typing import Any

from lecture.model.params import ParamError

PACES = ("lecturer", "student")


STATUSES = ("following", "detached", "presenter")


MAX_UI_BYTES = 8 * 1024          # one demo's page state (comparison shown, probed pixel), as JSON


MAX_PINS_BYTES = 256 * 1024      # one demo's plot pins (plot data), as JSON


MAX_MESSAGE = 1024 * 1024        # one classroom message


COUNTS_EVERY_S = 0.25            # the presenter's follower counts are sent at most this often


PUSH_DRAG_S = 0.12               # states closer than this: the lecturer drags, pushed frames are drafts


PUSH_REST_S = 0.13               # this long after the last state, the full-size frame is pushed


PUSH_DRAFT_SIZE = 320            # a pushed draft's largest size (the page's drafts are this size too)


PUSH_SIZES = (64, 1024)          # the sizes a follower may ask for


MAX_HANDINS = 30                 # the hand-ins a room keeps (the oldest is dropped)


HANDIN_EVERY_S = 5.0             # one socket's hand-ins: at most one this often


class ClassroomError(ValueError):
    """A classroom message that cannot be applied; the text names what was wrong."""


def empty_state() -> dict:
    return {"version": 0, "seq": None, "pace": "lecturer", "slide": None, "demos": {}, "pins": {},
            "shown": {"handin": None, "v": 0}, "handins": 0}


# -- validation and merge (shared by every store) ---------------------------------------------------
def _int(v, name, lo, hi):
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ClassroomError(f"{name}={str(v)[:20]!r} is not allowed: an integer from {lo} to {hi}")
    return v


def validate_update(update: Any, demos: dict, slide_ids: list[str]) -> dict:
    """A presenter's update, checked: {slide?, pace?, demos?: {id: {params, ui?}}, pins?: {id:
    {plot kind: [data]}}, seq?}.

    ``demos`` maps demo ids to lecture.deck.slides.Demo (their params are validated by the slide's own
    declaration, the same check as a frame request); ``slide_ids`` are the deck's slide ids."""
    if not isinstance(update, dict):
        raise ClassroomError("update must be an object {slide, pace, demos}")
    unknown = set(update) - {"type", "slide", "pace", "demos", "pins", "seq"}
    if unknown:
        raise ClassroomError(f"update has unknown fields {', '.join(sorted(unknown))[:80]}: "
                             "allowed slide, pace, demos, pins, seq")
    out: dict = {}
    if "seq" in update:
        out["seq"] = _int(update["seq"], "seq", 0, 2 ** 53)
    if "pace" in update:
        if update["pace"] not in PACES:
            raise ClassroomError(f"pace={str(update['pace'])[:20]!r} is not allowed: one of {', '.join(PACES)}")
        out["pace"] = update["pace"]
    if "slide" in update:
        s = update["slide"]
        if not isinstance(s, dict) or s.get("id") not in slide_ids:
            raise ClassroomError("slide must be {id, h, v, f} with the id of a slide of this deck")
        out["slide"] = {"id": s["id"], "h": _int(s.get("h", 0), "slide.h", 0, 10_000),
                        "v": _int(s.get("v", 0), "slide.v", 0, 10_000),
                        "f": _int(s.get("f", -1), "slide.f", -1, 1000)}
    if "demos" in update:
        ds = update["demos"]
        if not isinstance(ds, dict):
            raise ClassroomError("demos must be an object {demo id: {params, ui}}")
        out["demos"] = {}
        for demo_id, entry in ds.items():
            if demo_id not in demos:
                raise ClassroomError(f"unknown demo {str(demo_id)[:40]!r}: allowed {', '.join(demos)}")
            if not isinstance(entry, dict) or not isinstance(entry.get("params", {}), dict):
                raise ClassroomError(f"demos.{demo_id} must be {{params: {{name: value}}, ui: {{...}}}}")
            params = entry.get("params", {})
            try:
                demos[demo_id].validate(params)
            except ParamError as e:
                raise ClassroomError(f"demos.{demo_id}: {e}") from None
            ui = entry.get("ui", {})
            if not isinstance(ui, dict) or len(json.dumps(ui)) > MAX_UI_BYTES:
                raise ClassroomError(f"demos.{demo_id}.ui must be an object of at most {MAX_UI_BYTES} bytes as JSON")
            out["demos"][demo_id] = {"params": params, "ui": ui}
    if "pins" in update:
        # plot pins change rarely and weigh more: apart from the demos, so a slider's 60 updates a
        # second do not carry them
        ps = update["pins"]
        if not isinstance(ps, dict):
            raise ClassroomError("pins must be an object {demo id: {plot kind: [plot data, ...]}}")
        out["pins"] = {}
        for demo_id, pins in ps.items():
            if demo_id not in demos:
                raise ClassroomError(f"unknown demo {str(demo_id)[:40]!r} in pins: allowed {', '.join(demos)}")
            if not isinstance(pins, dict) or not all(isinstance(v, list) for v in pins.values()):
                raise ClassroomError(f"pins.{demo_id} must be an object {{plot kind: [plot data, ...]}}")
            if len(json.dumps(pins)) > MAX_PINS_BYTES:
                raise ClassroomError(f"pins.{demo_id} must be at most {MAX_PINS_BYTES} bytes as JSON")
            out["pins"][demo_id] = pins
    return out


def merge_update(state: dict, update: dict) -> dict:
    """The next state: ``update`` (validated) over ``state``, one version later. Each demo named
    in the update is replaced whole and stamped with the new version (so a follower can be sent
    only the demos that changed since the version it has)."""
    new = copy.deepcopy(state)
    new["version"] = state["version"] + 1
    new["seq"] = update.get("seq")
    if "pace" in update:
        new["pace"] = update["pace"]
    if "slide" in update:
        new["slide"] = update["slide"]
    for demo_id, entry in update.get("demos", {}).items():
        new["demos"][demo_id] = {**entry, "v": new["version"]}
    new.setdefault("pins", {})
    for demo_id, pins in update.get("pins", {}).items():
        new["pins"][demo_id] = {"pins": pins, "v": new["version"]}
    # set by the room, never by a presenter's update: the hand-in shown to the room (None: none) and
    # the version at which the list of hand-ins last changed (the presenters' list is fetched again)
    if "shown" in update:
        new["shown"] = {"handin": update["shown"], "v": new["version"]}
    if "handins" in update:
        new["handins"] = new["version"]
    return new


def delta(state: dict, since: int) -> dict:
    """What a follower that has version ``since`` needs: everything but the unchanged demos."""
    return {"type": "state", "version": state["version"], "base": since, "seq": state["seq"],
            "pace": state["pace"], "slide": state["slide"],
            "demos": {k: v for k, v in state["demos"].items() if v["v"] > since},
            "pins": {k: v for k, v in state.get("pins", {}).items() if v["v"] > since},
            **({"shown": shown} if (shown := state.get("shown")) and shown["v"] > since else {})}
