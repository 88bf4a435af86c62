"""What ``fingerplan verify`` checks a plan against: the world the user names, and how it differs from the file's."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np

from fingerplan.errors import DomainError, InvalidInputError
from fingerplan.manipulation.physical import PhysicalSettings, hand_scene
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.model.contacts import GraspedObject
from fingerplan.model.objects import named_surface
from fingerplan.model.stability import StabilitySpec

__all__ = ["differences", "file_assumptions", "world_of"]


def world_of(
    args: argparse.Namespace, made_for: ManipulationSetup, physics: PhysicalSettings
) -> ManipulationSetup | None:
    """The world ``verify`` is asked to check against (``--hand``, ``--object``, physics), or None: the file's.

    Another object gets the force bound and disturbance of its own weight and size (the
    file's were resolved for the plan's object) unless they are stated.

    Raises:
        InvalidInputError: a flag that has no meaning here or without its companion
            (``--tip-radius``; ``--scale`` or ``--convex-hull`` without ``--object``;
            ``--tips`` without ``--hand``; ``--package-dir`` alone finds the plan's own hand's meshes).
    """
    if physics.tip_radius is not None:
        raise InvalidInputError("--tip-radius sets a hand to plan with; verify takes the plan's hand or --hand", None)
    if args.object is None and (args.scale != 1.0 or args.convex_hull):
        raise InvalidInputError("--scale and --convex-hull size the object of --object; give it", None)
    if args.hand is None and args.tips:
        raise InvalidInputError("--tips and --package-dir belong to the hand file of --hand; give it", None)
    if args.hand is not None:
        return hand_scene(args.hand, physics, args.object, args.scale, args.convex_hull, args.tips, args.package_dir)[0]
    if args.object is not None:
        own = StabilitySpec.from_dict(made_for.stability.to_dict())
        stated = replace(own, max_force=None, disturbance_force=None, disturbance_torque=None)
        obj = GraspedObject(named_surface(args.object, args.scale, args.convex_hull))
        return ManipulationSetup(made_for.hand, obj, made_for.model.contact_tolerance, physics.stability(stated))
    return None if physics == PhysicalSettings() else physics.setup(base=made_for)


def differences(made_for: ManipulationSetup, world: ManipulationSetup) -> list[str]:
    """What differs between the world a plan was made for and the one it is checked in, a line each."""
    a, b = made_for.stability, world.stability

    def thing(setup: ManipulationSetup) -> str:
        return f"{getattr(setup.obj.surface, 'name', 'an object')}, radius {setup.object_radius:.4g} m"

    same_object = json.dumps(made_for.obj.spec(), sort_keys=True) == json.dumps(world.obj.spec(), sort_keys=True)
    rows = [
        ("hand", f"SHA-256 {made_for.hand.urdf_sha256[:12]}", f"SHA-256 {world.hand.urdf_sha256[:12]}"),
        ("object", thing(made_for), thing(world) if not same_object else thing(made_for)),
        ("mu", f"{a.mu:g}", f"{b.mu:g}"),
        ("mass", f"{a.mass:g} kg", f"{b.mass:g} kg"),
        ("gravity", ", ".join(f"{g:g}" for g in a.gravity), ", ".join(f"{g:g}" for g in b.gravity)),
        ("force bound", f"{a.max_force:g} N", f"{b.max_force:g} N"),
        ("disturbance", f"{a.disturbance_force:g} N", f"{b.disturbance_force:g} N"),
    ]
    return [f"{name:24s} made for {mine}, checked at {theirs}" for name, mine, theirs in rows if mine != theirs]


def file_assumptions(setup: ManipulationSetup) -> tuple[str, list[str]]:
    """The physics a plan file assumes (one line), and its doubts: implausible values, values not the defaults."""
    st = setup.stability
    try:
        default = StabilitySpec(mass=st.mass, gravity=st.gravity).resolved(setup.object_radius)
    except DomainError:  # weightless: the defaults state no disturbance to compare with
        default = st
    g = float(np.linalg.norm(st.gravity))
    line = (
        f"assumed (from the file)  mu {st.mu:g}, mass {st.mass:g} kg, gravity {g:.3g} m/s^2, force bound "
        f"{st.max_force:.3g} N, disturbance {st.disturbance_force:.3g} N, closure required: {st.require_closure}"
    )
    keys = ("mu", "max_force", "disturbance_force", "disturbance_torque", "require_closure", "facets")
    differ = [
        f"{k} {float(getattr(st, k)):.4g} (default {float(getattr(default, k)):.4g})"
        for k in keys
        if not np.isclose(float(getattr(st, k)), float(getattr(default, k)), rtol=1e-9)
    ]
    doubts = []
    if abs(g - 9.81) > 0.1:
        doubts.append(f"warning: gravity {g:.3g} m/s^2 is not the Earth's (9.81)")
    if st.mu > 2.0:
        doubts.append(f"warning: mu {st.mu:g} is above 2, more than rubber on rubber")
    if differ:
        doubts.append(f"not the defaults: {', '.join(differ)}")
    return line + ("; as the defaults" if not differ else "; not the defaults: " + ", ".join(differ)), doubts
