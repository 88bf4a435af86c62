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
        parts.append(
            f'<joint name="{f}_base_fixed" type="fixed"><parent link="palm"/><child link="{f}_base"/>'
            f'<origin xyz="{x} {y} 0" rpy="0 0 {yaw}"/></joint><link name="{f}_base"/>'
        )
        parts.append(
            f'<joint name="{f}_j1" type="revolute"><parent link="{f}_base"/><child link="{f}_yaw"/>'
            f'<axis xyz="0 0 1"/><limit lower="-0.7853981634" upper="2.3561944902" effort="150" velocity="2"/></joint>'
            f'<link name="{f}_yaw"/>'
        )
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
