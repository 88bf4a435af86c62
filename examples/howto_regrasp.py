"""How to: regrasp, the object held still while every finger moves to a new contact.

The current contacts are the ones a contact rule gives at the object's pose:
``thesis_contacts(setup, rotation, position)`` (the thesis rule; its ``subsegment``
argument only labels an error message) or ``select_contacts(...)`` (contact selection).
``regrasp_contacts`` chooses new ones at least ``shift`` metres from the current ones,
reachable along the relocation path and held stably in some order of the fingers;
``regrasp_task`` makes the task, and any planner plans it (a finger the others cannot hold
the object without would be kept, ``new.staying``, and then the stratified planner refuses).

Run: python examples/howto_regrasp.py
"""

import numpy as np

import fingerplan as fp
from fingerplan.manipulation.contact_rules import thesis_contacts

setup = fp.ManipulationSetup()
rotation, position = np.eye(3), np.zeros(3)
current = thesis_contacts(setup, rotation, position)  # a Grasp: fitted (u, v, z), points, joints q
print("current contacts (u, v):", np.round(current.fitted[:, :2], 3).tolist())
new = fp.regrasp_contacts(setup, rotation, position, current.fitted, shift=0.2)
print("new contacts (u, v):    ", np.round(new.fitted[:, :2], 3).tolist())
print("moved by [m]:", np.round(np.linalg.norm(new.points - current.points, axis=1), 3).tolist())

task = fp.regrasp_task(new.fitted, rotation, position, keep=new.staying)  # staying: fingers that cannot let go
plan = fp.plan(task, setup, planner="stratified", settings=fp.PlannerSettings(dt=0.05))
print(plan.report.summary())
print("relocation order:", [ph.finger for ph in plan.phases if ph.kind.value == "lift"])
