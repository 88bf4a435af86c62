"""A plan as MuJoCo keyframes: the scene `fingerplan simulate` builds, with a ``<key>`` a sample.

`keyframe_mjcf()` writes the MJCF of the set-up (the hand, the object on its free joint,
the servos and motors: [`build_model()`][fingerplan.sim.model.build_model]) with a
``<keyframe>`` section: one ``<key>`` per plan sample, its ``time`` the plan's time from
the start, its ``qpos`` the hand's joint angles at MuJoCo's addresses and the object's
planned pose (position, then the ``w x y z`` quaternion), its name the sample and stratum
(``s0042 S1234``). Open it in MuJoCo's viewer (``python -m mujoco.viewer --mjcf plan.xml``)
and step through the keys, or load a key with ``mujoco.mj_resetDataKeyframe``. The file
sets poses, not controls: its servos have zero gain until a controller sets them (as
fingerplan's replay does). Meshes are written into the file (vertices inline): it stands
alone.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any

import numpy as np

from fingerplan.errors import ModelError
from fingerplan.sim.model import SimModel, SimOptions, _fmt, _mujoco, build_model

__all__ = ["keyframe_mjcf"]


def keyframe_mjcf(plan: Any, setup: Any, options: SimOptions | None = None, *, scene: SimModel | None = None) -> str:
    """The MJCF text of ``plan``'s scene with a keyframe per sample (module documentation).

    ``plan`` is a `ManipulationPlan` or a loaded plan file, ``setup`` its set-up; ``scene``
    the set-up's model from `build_model()`, if already built (``options`` then unused).

    Raises:
        ModelError: MuJoCo is not installed, or refuses the model or its keyframes.
    """
    mujoco = _mujoco()
    sm = scene if scene is not None else build_model(setup, options)
    traj, q = plan.trajectory, np.asarray(plan.joints.q, dtype=float)
    qpos = np.tile(np.asarray(sm.model.qpos0, dtype=float), (len(q), 1))
    qpos[:, sm.qpos_of] = q
    adr = sm.object_qpos
    qpos[:, adr : adr + 3] = traj.position
    for n, rotation in enumerate(traj.rotation):
        mujoco.mju_mat2Quat(qpos[n, adr + 3 : adr + 7], np.ascontiguousarray(rotation).ravel())
    root = ET.fromstring(sm.xml)
    keys = ET.SubElement(root, "keyframe")
    for n in range(len(q)):
        ET.SubElement(
            keys,
            "key",
            name=f"s{n:04d} {traj.label[n]}",
            time=repr(float(traj.t[n] - traj.t[0])),
            qpos=_fmt(qpos[n]),
        )
    xml = ET.tostring(root, encoding="unicode")
    try:
        mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:  # pragma: no cover - the scene compiled without its keys
        raise ModelError(f"MuJoCo refused the plan's keyframes: {exc}") from exc
    return xml
