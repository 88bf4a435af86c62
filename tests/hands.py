"""Test hands written here: the thesis layout with other link lengths, moved bases, or four joints a finger."""

from __future__ import annotations

import math

THESIS_BASES = ((1.0, 1.0, math.pi), (1.0, -1.0, math.pi / 2), (-1.0, 1.0, -math.pi / 2), (-1.0, -1.0, 0.0))


def _capsule(name: str, length: float, offset: float) -> str:
    return (
        f'<collision name="{name}_capsule"><origin xyz="0 0 {offset}"/>'
        f'<geometry><cylinder radius="0.02" length="{length}"/></geometry></collision>'
        f'<collision_checking><capsule name="{name}_capsule"/></collision_checking>'
    )


def _base_and_yaw(f: str, x: float, y: float, yaw: float, effort: float, velocity: float) -> str:
    """Finger ``f``'s base fixed on the palm at ``(x, y)``, turned by ``yaw``, and its yaw joint (the thesis' range)."""
    return (
        f'<joint name="{f}_base_fixed" type="fixed"><parent link="palm"/><child link="{f}_base"/>'
        f'<origin xyz="{x} {y} 0" rpy="0 0 {yaw}"/></joint><link name="{f}_base"/>'
        f'<joint name="{f}_j1" type="revolute"><parent link="{f}_base"/><child link="{f}_yaw"/>'
        f'<axis xyz="0 0 1"/><limit lower="-0.7853981634" upper="2.3561944902" effort="{effort}" '
        f'velocity="{velocity}"/></joint><link name="{f}_yaw"/>'
    )


def hand_urdf(link: float = 1.0, bases=THESIS_BASES, four_joints: bool = False) -> str:
    """A URDF of four thesis-like fingers: yaw, pitch, pitch (and with ``four_joints`` a third pitch).

    ``link`` is the length of both links [m]; ``bases`` the (x, y, yaw) of each finger's base.
    With ``four_joints`` the second link is split in two halves with a joint between them
    (axis like joint 3, limits +-0.6 rad): a redundant finger. Like the thesis hand: link
    capsules of radius 0.02 m up to 5 mm before the fingertip, a fingertip sphere of radius
    0.03 m, 150 N m and 2 rad/s per joint.
    """
    parts = ['<?xml version="1.0"?>', '<robot name="test_hand">', '<link name="palm"/>']
    for i, (x, y, yaw) in enumerate(bases, start=1):
        f = f"f{i}"
        parts.append(_base_and_yaw(f, x, y, yaw, effort=150, velocity=2))
        parts.append(
            f'<joint name="{f}_j2" type="revolute"><parent link="{f}_yaw"/><child link="{f}_link1"/>'
            f'<axis xyz="0 1 0"/><limit lower="-0.3" upper="3.9" effort="150" velocity="2"/></joint>'
            f'<link name="{f}_link1">{_capsule(f"{f}_link1", link, link / 2)}</link>'
        )
        last = f"{f}_link2"
        if not four_joints:
            parts.append(
                f'<joint name="{f}_j3" type="revolute"><parent link="{f}_link1"/><child link="{f}_link2"/>'
                f'<origin xyz="0 0 {link}"/><axis xyz="0 -1 0"/>'
                f'<limit lower="0.01" upper="3.1315926536" effort="150" velocity="2"/></joint>'
                f'<link name="{f}_link2">{_capsule(f"{f}_link2", link - 0.005, (link - 0.005) / 2)}</link>'
            )
            tip_at = link
        else:
            half = link / 2
            parts.append(
                f'<joint name="{f}_j3" type="revolute"><parent link="{f}_link1"/><child link="{f}_link2"/>'
                f'<origin xyz="0 0 {link}"/><axis xyz="0 -1 0"/>'
                f'<limit lower="0.01" upper="3.1315926536" effort="150" velocity="2"/></joint>'
                f'<link name="{f}_link2">{_capsule(f"{f}_link2", half, half / 2)}</link>'
                f'<joint name="{f}_j4" type="revolute"><parent link="{f}_link2"/><child link="{f}_link3"/>'
                f'<origin xyz="0 0 {half}"/><axis xyz="0 -1 0"/>'
                f'<limit lower="-0.6" upper="0.6" effort="150" velocity="2"/></joint>'
                f'<link name="{f}_link3">{_capsule(f"{f}_link3", half - 0.005, (half - 0.005) / 2)}</link>'
            )
            last, tip_at = f"{f}_link3", half
        parts.append(
            f'<joint name="{f}_tip_fixed" type="fixed"><parent link="{last}"/><child link="{f}_tip"/>'
            f'<origin xyz="0 0 {tip_at}"/></joint><link name="{f}_tip">'
            '<collision><geometry><sphere radius="0.03"/></geometry></collision></link>'
        )
    parts.append("</robot>")
    return "\n".join(parts)


def small_hand_urdf() -> str:
    """A lab's own small hand: four fingers of a yaw and three pitch joints on 5/4/3 cm links.

    Bases at (+-35, +-35) mm with the thesis' base yaws; 6 mm link capsules, 8 mm fingertip
    spheres, 1 N m and 5 rad/s a joint (issue 38's 4x4-joint hand).
    """
    links = (0.05, 0.04, 0.03)
    parts = ['<?xml version="1.0"?>', '<robot name="small_hand">', '<link name="palm"/>']
    for i, (x, y, yaw) in enumerate(THESIS_BASES, start=1):
        f = f"f{i}"
        parts.append(_base_and_yaw(f, 0.035 * x, 0.035 * y, yaw, effort=1, velocity=5))
        parent, at = f"{f}_yaw", 0.0
        for k, (length, lower, upper, sign) in enumerate(
            zip(links, (-0.3, 0.01, -0.2), (3.9, 2.6, 2.2), (1, -1, -1)), start=1
        ):
            link = f"{f}_l{k}"
            parts.append(
                f'<joint name="{f}_j{k + 1}" type="revolute"><parent link="{parent}"/><child link="{link}"/>'
                f'<origin xyz="0 0 {at}"/><axis xyz="0 {sign} 0"/>'
                f'<limit lower="{lower}" upper="{upper}" effort="1" velocity="5"/></joint>'
                f'<link name="{link}"><collision name="{link}_capsule"><origin xyz="0 0 {(length - 0.009) / 2}"/>'
                f'<geometry><cylinder radius="0.006" length="{length - 0.009}"/></geometry></collision>'
                f'<collision_checking><capsule name="{link}_capsule"/></collision_checking></link>'
            )
            parent, at = link, length
        parts.append(
            f'<joint name="{f}_tip_fixed" type="fixed"><parent link="{parent}"/><child link="{f}_tip"/>'
            f'<origin xyz="0 0 {at}"/></joint><link name="{f}_tip">'
            '<collision><geometry><sphere radius="0.008"/></geometry></collision></link>'
        )
    parts.append("</robot>")
    return "\n".join(parts)
