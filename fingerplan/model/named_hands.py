"""Hands by name or by file: the shipped and packaged hands, any URDF or MJCF, fingertips found in the tree.

`load_hand()` takes what a user names on the command line (``--hand``):

* a named hand (`NAMED_HANDS`): ``thesis`` (the shipped URDF of the thesis' four-finger
  hand), ``allegro-right`` and ``allegro-left`` (the Allegro hand's URDFs and meshes from
  ``example-robot-data``, the ``[hands]`` extra), ``leap`` (the shipped URDF of the right
  LEAP hand, written from its authors' published numbers: ``robots/leap_hand_right.urdf``);
* the path of a URDF (``.urdf``) or MJCF (``.xml``) file, with the fingertip frames
  given (``tips``) or found: every leaf link (one with no child) at the end of a chain of
  three or more revolute joints, one per distal joint (where a distal joint carries
  several leaves, the one with a sphere collision shape).

Each named hand carries the task a first command asks of it (`HandDefaults`): the
object, where it is held and which way gravity pulls, sized for the hand's workspace. A
hand from a file gets them from its kinematics (`auto_defaults()`): a sphere centred
where the fingertips meet at mid-range joints.
"""

from __future__ import annotations

import importlib.metadata
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan.errors import InvalidInputError, ModelError
from fingerplan.model._description import is_revolute, read_description, shipped_urdf
from fingerplan.model.hand import Hand, load_thesis_hand

__all__ = [
    "DEFAULT_DENSITY",
    "NAMED_HANDS",
    "HandDefaults",
    "NamedHand",
    "auto_defaults",
    "find_tip_frames",
    "hand_from_spec",
    "load_hand",
    "named_package_dirs",
]


#: The density [kg/m^3] of an object held by a hand other than the thesis': a light solid
#: (hard foam, light wood); a ball of 35 mm radius weighs 90 g.
DEFAULT_DENSITY = 500.0


@dataclass(frozen=True)
class HandDefaults:
    """The task a hand is first asked to do: the object, its centre, gravity, the object's density.

    Attributes:
        object: The object by name ([`named_surface()`][fingerplan.model.objects.named_surface]).
        position: The object's centre [m] in the palm frame.
        gravity: Gravity [m/s^2] in the palm frame.
        density: The object's density [kg/m^3] (its mass: that times its volume), or None
            for the stability spec's 1 kg (the thesis hand's egg).
    """

    object: str
    position: tuple[float, float, float]
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    density: float | None = DEFAULT_DENSITY


def _erd_urdf(name: str) -> tuple[Path, Path]:
    """The path of an example-robot-data URDF and the share folder its ``package://`` paths start in."""
    try:
        share = Path(str(importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")))
    except importlib.metadata.PackageNotFoundError:
        raise ModelError('this hand comes from example-robot-data: pip install "fingerplan[hands]"') from None
    return share / "example-robot-data/robots/allegro_hand_description/urdf" / name, share


def _allegro(side: str) -> Callable[[], Hand]:
    def load() -> Hand:
        urdf, share = _erd_urdf(f"allegro_{side}_hand.urdf")
        return Hand(urdf, ALLEGRO_TIPS, package_dirs=[share])

    return load


def _erd_share() -> list[str]:
    return [str(_erd_urdf("")[1])]


ALLEGRO_TIPS = ("link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip")
# The Allegro's ball: 35 mm, 0.10 m in front of the palm, gravity pressing it onto the
# fingertips (the hand turned palm up, tilted: examples/allegro_regrasp.py).
_UP = 9.81 * np.array([-0.49, 0.0, 0.87]) / np.linalg.norm([-0.49, 0.0, 0.87])
_ALLEGRO_GRAVITY = (float(_UP[0]), float(_UP[1]), float(_UP[2]))


LEAP_TIPS = ("if_tip", "mf_tip", "rf_tip", "th_tip")


def _leap() -> Hand:
    return Hand(shipped_urdf("leap_hand_right.urdf"), LEAP_TIPS)


@dataclass(frozen=True)
class NamedHand:
    """A hand known by name.

    Attributes:
        name: Its name (``--hand NAME``).
        summary: One line on what it is.
        source: Where its description comes from.
        defaults: The task a first command asks of it.
        loader: Builds the hand.
        packages: The folders its ``package://`` meshes are found in, on this machine.
    """

    name: str
    summary: str
    source: str
    defaults: HandDefaults
    loader: Callable[[], Hand]
    packages: Callable[[], list[str]] = list

    def load(self) -> Hand:
        """The hand (its `Hand.name` set).

        Raises:
            ModelError: its description is not installed (the message names the extra).
        """
        hand = self.loader()
        hand.name = self.name
        return hand


def hand_from_spec(
    spec: Any, package_dirs: Sequence[str | os.PathLike[str]] | None = None, local_paths: bool = False
) -> Hand:
    """`Hand.from_spec()` with its ``package://`` meshes found on this machine.

    In ``package_dirs`` if given; else, with ``local_paths`` (a spec made on this machine
    with `Hand.spec(local_paths=True)`), in the folders it names; else in the folders of the
    named hand the spec names (or, for a spec of an older format, whose description it
    holds: `named_package_dirs()`).

    Raises:
        ModelError: as for `Hand.from_spec()`, or a named hand that is not installed here.
    """
    if package_dirs is None and local_paths and isinstance(spec, dict) and spec.get("package_dirs"):
        package_dirs = [str(d) for d in spec["package_dirs"]]
    if package_dirs is None and isinstance(spec, dict) and isinstance(spec.get("urdf"), str):
        if spec.get("named") is not None or "package://" in spec["urdf"] or "<mesh" in spec["urdf"]:
            package_dirs = named_package_dirs(spec.get("named"), str(spec.get("urdf_sha256")))
    hand = Hand.from_spec(spec, package_dirs)
    named = spec.get("named") if isinstance(spec, dict) else None
    if isinstance(named, str) and named in NAMED_HANDS:
        hand.name = named
    return hand


def named_package_dirs(name: str | None, digest: str) -> list[str]:
    """Where a hand spec's ``package://`` meshes are on this machine: its named hand's folders.

    A spec without a name (an older plan file) is matched to a named hand by its
    description's SHA-256 ``digest``; no match: no folders.

    Raises:
        ModelError: the spec names a hand that does not exist, or whose package is not installed.
    """
    if name is not None:
        if not isinstance(name, str) or name not in NAMED_HANDS:
            raise ModelError(f"the spec names the hand {name!r}, which is none of {sorted(NAMED_HANDS)}")
        return NAMED_HANDS[name].packages()
    entry = _installed_digests().get(digest)
    return [] if entry is None else NAMED_HANDS[entry].packages()


@lru_cache(maxsize=1)
def _installed_digests() -> dict[str, str]:
    """The SHA-256 of each installed named hand's description -> its name (each hand loaded once a process)."""
    out = {}
    for entry in NAMED_HANDS.values():
        try:
            out[entry.load().urdf_sha256] = entry.name
        except ModelError:  # not installed here
            continue
    return out


NAMED_HANDS: dict[str, NamedHand] = {
    "thesis": NamedHand(
        "thesis",
        "the thesis' four three-joint fingers, 1 m links, on a 2 m square palm",
        "fingerplan/robots/fingerplan_hand.urdf (shipped)",
        HandDefaults("egg", (0.0, 0.0, 0.0), density=None),
        load_thesis_hand,
    ),
    "allegro-right": NamedHand(
        "allegro-right",
        "Wonik Allegro hand, right: four four-joint fingers, 12 mm fingertip spheres",
        "example-robot-data (BSD-3-Clause), robots/allegro_hand_description; the [hands] extra",
        HandDefaults("sphere:0.035", (0.10, 0.0, 0.03), _ALLEGRO_GRAVITY),
        _allegro("right"),
        _erd_share,
    ),
    "allegro-left": NamedHand(
        "allegro-left",
        "Wonik Allegro hand, left: four four-joint fingers, 12 mm fingertip spheres",
        "example-robot-data (BSD-3-Clause), robots/allegro_hand_description; the [hands] extra",
        HandDefaults("sphere:0.035", (0.10, 0.0, 0.03), _ALLEGRO_GRAVITY),
        _allegro("left"),
        _erd_share,
    ),
    "leap": NamedHand(
        "leap",
        "LEAP hand, right: four four-joint fingers, 11 mm fingertip spheres, box collision shapes",
        "fingerplan/robots/leap_hand_right.urdf (shipped; from LEAP_Hand_Sim and MuJoCo Menagerie, MIT)",
        # A ball of 35 mm radius between the thumb and the three fingers, 9 cm out on the
        # palm's side (palm frame -z), the palm facing up (gravity along the palm's +z).
        HandDefaults("sphere:0.035", (-0.035, -0.03, -0.09), (0.0, 0.0, 9.81)),
        _leap,
    ),
}


def find_tip_frames(model: pin.Model, collision: pin.GeometryModel) -> tuple[str, ...]:
    """The fingertip frames of a hand: leaf links ending chains of three or more revolute joints.

    One per distal joint; where a distal joint carries several leaf links, the one with a
    sphere collision shape. In the order of the description.

    Raises:
        ModelError: no such leaf, or a distal joint with several candidates (named, with
            the way to choose: ``tips`` / ``--tips``).
    """
    # A body is a leaf if no body or joint hangs below it (an MJCF site or a sensor frame may).
    links = (pin.FrameType.BODY, pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT)
    parents = {int(f.parentFrame) for f in model.frames if f.type in links}
    spheres = {int(g.parentFrame) for g in collision.geometryObjects if type(g.geometry).__name__ == "Sphere"}
    by_joint: dict[int, list[int]] = {}
    for k, frame in enumerate(model.frames):
        if frame.type != pin.FrameType.BODY or k in parents or frame.parentJoint == 0:
            continue
        chain, jid = 0, int(frame.parentJoint)
        while jid > 0:
            chain += is_revolute(model, jid)
            jid = int(model.parents[jid])
        if chain >= 3:
            by_joint.setdefault(int(frame.parentJoint), []).append(k)
    if not by_joint:
        raise ModelError("the hand has no leaf link at the end of three or more revolute joints: name the tips")
    tips = []
    for joint, frames in by_joint.items():
        if len(frames) > 1:
            frames = [k for k in frames if k in spheres] or frames
        if len(frames) > 1:
            names = sorted(model.frames[k].name for k in frames)
            raise ModelError(
                f"joint {model.names[joint]!r} ends in several leaf links {names}: name the fingertips (--tips)"
            )
        tips.append(frames[0])
    return tuple(model.frames[k].name for k in sorted(tips))


def load_hand(
    hand: str | os.PathLike[str],
    tips: Sequence[str] | None = None,
    package_dirs: Sequence[str | os.PathLike[str]] | None = None,
) -> Hand:
    """The hand ``hand`` names: a named hand (`NAMED_HANDS`), or a URDF or MJCF file.

    Raises:
        InvalidInputError: neither a named hand nor an existing file; ``tips`` or
            ``package_dirs`` given for a named hand.
        ModelError: the file cannot be read or parsed, or its fingertips cannot be found.
    """
    text = str(hand)
    if text in NAMED_HANDS:
        if tips or package_dirs:
            raise InvalidInputError(f"the named hand {text!r} has its own fingertips and meshes", text)
        return NAMED_HANDS[text].load()
    path = Path(text)
    if not path.is_file():
        raise InvalidInputError(
            f"unknown hand {text!r}: one of {sorted(NAMED_HANDS)}, or the path of a .urdf or .xml (MJCF) file", text
        )
    described = read_description(path, package_dirs)  # parsed once: for the tips and for the hand
    if not tips:
        tips = find_tip_frames(described.model, described.collision)
    return Hand(described, list(tips))


def auto_defaults(hand: Hand) -> HandDefaults:
    """A sphere where the fingertips meet: centred on their mean at mid-range joints, reaching in to them.

    Its radius is the fingertips' mean distance from that centre, less their radius, and
    at least twice the fingertip radius. Gravity along the palm's -z; `DEFAULT_DENSITY`.
    """
    tips = hand.fingertip_positions(hand.neutral())
    centre = tips.mean(axis=0)
    radius = hand.tip_radius(1)
    reach = float(np.mean(np.linalg.norm(tips - centre, axis=1))) - radius
    where = (float(centre[0]), float(centre[1]), float(centre[2]))
    return HandDefaults(f"sphere:{max(reach, 2 * radius, 1e-3):.4g}", where)
