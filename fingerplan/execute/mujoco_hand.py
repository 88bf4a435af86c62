"""The executor's MuJoCo hand: pieces run one after another on one simulated hand and object, perturbed.

A `MujocoHand` is a [`SimSession`][fingerplan.sim.session.SimSession] (the replay's
controller and model, the state carried from piece to piece) in a world changed by a
[`Perturbation`][fingerplan.execute.perturb.Perturbation]: the contacts' friction coefficient
and the object's mass scaled, its centre of mass moved, a push applied to it, and noise on the
pose it reports. The controller asks the fingers for the forces planned for the *planned*
mass: it does not know the perturbation; the executor sees it only through the object's pose.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan.execute.hands import Observation, Piece
from fingerplan.execute.perturb import Perturbation
from fingerplan.execute.replan import planned_setup
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.sim.model import _mujoco, build_model
from fingerplan.sim.session import Run, SimSession
from fingerplan.sim.settings import SimSettings

__all__ = ["MujocoHand", "open_loop"]


class MujocoHand:
    """The MuJoCo replay as an executed hand (`ExecutedHand`), in a perturbed world.

    Args:
        setup: The planned hand and object.
        settings: The replay's settings.
        perturbation: What the simulated world gets wrong (default: nothing).

    Attributes:
        runs: Every piece's run (its ticks, trace and forces), in order.
        session: The simulation.
    """

    def __init__(
        self, setup: ManipulationSetup, settings: SimSettings | None = None, perturbation: Perturbation | None = None
    ) -> None:
        st = settings or SimSettings()
        self.perturbation = pert = perturbation or Perturbation()
        mu = float(setup.stability.mu if st.model.friction is None else st.model.friction)
        st = replace(st, model=replace(st.model, friction=mu * pert.friction))
        sm = build_model(setup, st.model)
        body = int(sm.model.geom_bodyid[sm.object_geom])
        sm.model.body_mass[body] *= pert.mass
        sm.model.body_inertia[body] *= pert.mass
        sm.model.body_ipos[body] += np.asarray(pert.com_offset)
        sm.mass *= pert.mass
        mujoco = _mujoco()
        mujoco.mj_setConst(sm.model, mujoco.MjData(sm.model))  # the derived masses and contact weights
        self._body = body
        self.session = SimSession(setup, st, sm)
        self.session.on_tick = self._push
        self.runs: list[Run] = []
        self._rng = np.random.default_rng(pert.seed)

    @property
    def clock(self) -> float:
        """The execution's time [s]: since the object was released (0 before)."""
        released = self.session.released
        return 0.0 if released is None else self.session.time - released

    def _push(self, session: SimSession) -> None:
        """The push at the present tick (the force on the object's centre of mass, no torque)."""
        session.data.xfrc_applied[self._body, :3] = self.perturbation.push_at(self.clock)

    def execute(self, piece: Piece) -> Observation:
        """Run ``piece`` in MuJoCo from where the last one left the hand and the object, and observe."""
        run = self.session.run(piece.joints, piece.rotation, piece.position, piece.labels, piece.phase, piece.setup)
        self.runs.append(run)
        trace, sm, data = run.trace, self.session.sm, self.session.data
        last = trace.ticks - 1
        rotation, position = trace.rotation[last].copy(), trace.position[last].copy()
        seen_r, seen_p = self.perturbation.noisy(self._rng, rotation, position)
        return Observation(
            time=self.clock,
            rotation=seen_r,
            position=seen_p,
            q=np.asarray(data.qpos[sm.qpos_of], dtype=float).copy(),
            touching=tuple(bool(x) for x in trace.touching[last]),
            dropped=bool(trace.dropped),
            true_rotation=rotation,
            true_position=position,
        )

    def trace_arrays(self) -> dict[str, Any]:
        """The simulated object's pose at every tick of every run, on one clock (for the report and plots)."""
        t, rot, pos, run_of = [], [], [], []
        dt = 1.0 / self.session.settings.control_rate
        for k, run in enumerate(self.runs):
            n = run.trace.ticks
            t.append(run.start_time - (self.session.released or 0.0) + dt * np.arange(1, n + 1))
            rot.append(run.trace.rotation[:n])
            pos.append(run.trace.position[:n])
            run_of.append(np.full(n, k))
        if not t:
            return {"t": np.zeros(0), "rotation": np.zeros((0, 3, 3)), "position": np.zeros((0, 3)), "run": []}
        return {
            "t": np.concatenate(t),
            "rotation": np.concatenate(rot),
            "position": np.concatenate(pos),
            "run": np.concatenate(run_of),
        }


def open_loop(
    setup: ManipulationSetup,
    plan: Any,
    settings: SimSettings | None = None,
    perturbation: Perturbation | None = None,
) -> dict[str, Any]:
    """The whole plan run once in the same perturbed world, nothing corrected: what the closed loop is compared with.

    The fingers are asked for the forces of the friction the plan was made at (as the closed
    loop's first piece asks them). Returns the final orientation error from the task's goal
    [deg], the position error [m], whether the object dropped, and the error over time (``t``,
    ``goal_error_deg``).
    """
    hand = MujocoHand(setup, settings, perturbation)
    tr = plan.trajectory
    whole = Piece(plan.joints, tr.rotation, tr.position, tuple(tr.label), np.asarray(tr.phase), (), 0, 0)
    whole = replace(whole, setup=planned_setup(plan, setup))
    last = hand.execute(whole)
    arrays = hand.trace_arrays()
    goal_r, goal_p = plan.task.goal_rotation, plan.task.goal_position
    errors = np.degrees([np.linalg.norm(pin.log3(goal_r.T @ r)) for r in arrays["rotation"]])
    return {
        "final_error_deg": float(errors[-1]),
        "final_error_m": float(np.linalg.norm(arrays["position"][-1] - goal_p)),
        "dropped": last.dropped,
        "t": arrays["t"],
        "goal_error_deg": errors,
    }
