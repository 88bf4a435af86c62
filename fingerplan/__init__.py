"""fingerplan: stratified motion and manipulation planning for multi-fingered hands.

The public API of the manipulation layer, in the order data flows through it::

    import fingerplan as fp

    task = fp.rotation_task([1, 1, 1], np.radians(30))          # what to do
    setup = fp.ManipulationSetup()                               # the hand and the object
    plan = fp.plan(task, setup, planner="decomposed")            # a verified plan (or a named error)
    fp.export_plan(plan, "plan.json")                            # JSON, NPZ or CSV
    report = fp.verify(fp.load_plan("plan.json"), setup)         # checked again from the file

These are the names at the top; the rest stays importable from its module (the planners
and their options from [`fingerplan.manipulation.planners`][fingerplan.manipulation.planners]
and [`fingerplan.manipulation.settings`][fingerplan.manipulation.settings], relocation paths
from [`fingerplan.manipulation.relocation`][fingerplan.manipulation.relocation], the limits
from [`fingerplan.manipulation.limits`][fingerplan.manipulation.limits]).

The robot-free core (Lie brackets, P. Hall basis, stratified and decomposed planning) is in
[`fingerplan.core`][fingerplan.core]; the hand, object and contact models in
[`fingerplan.model`][fingerplan.model].
"""

from fingerplan._command import interrupt_in_one_line as _one_line

with _one_line():  # the command says one line when Ctrl-C comes during this (long) import
    from fingerplan.errors import FingerplanError, InvalidInputError, PlanningError, VerificationError
    from fingerplan.manipulation.contact_rules import ThesisContacts
    from fingerplan.manipulation.contact_selection import SelectedContacts, regrasp_contacts
    from fingerplan.manipulation.context import PlanningContext
    from fingerplan.manipulation.export import export_plan, load_plan
    from fingerplan.manipulation.plan import ManipulationPlan
    from fingerplan.manipulation.planners import PLANNERS, plan
    from fingerplan.manipulation.report import VerificationReport
    from fingerplan.manipulation.settings import PlannerSettings
    from fingerplan.manipulation.setup import ManipulationSetup
    from fingerplan.manipulation.tasks import ObjectTask, path_task, pose_task, regrasp_task, rotation_task
    from fingerplan.manipulation.timing import TimeLaw
    from fingerplan.manipulation.verify import verify
    from fingerplan.model.contacts import GraspedObject
    from fingerplan.model.hand import Hand, load_thesis_hand
    from fingerplan.model.meshes import mesh_surface
    from fingerplan.model.objects import named_surface
    from fingerplan.model.radial import superquadric
    from fingerplan.model.shapes import egg, ellipsoid, sphere
    from fingerplan.model.stability import StabilitySpec
    from fingerplan.model.surfaces import Surface

__version__ = "0.1.0"

__all__ = [
    "PLANNERS",
    "FingerplanError",
    "GraspedObject",
    "Hand",
    "InvalidInputError",
    "ManipulationPlan",
    "ManipulationSetup",
    "ObjectTask",
    "PlannerSettings",
    "PlanningContext",
    "PlanningError",
    "SelectedContacts",
    "StabilitySpec",
    "Surface",
    "ThesisContacts",
    "TimeLaw",
    "VerificationError",
    "VerificationReport",
    "__version__",
    "egg",
    "ellipsoid",
    "export_plan",
    "load_plan",
    "load_thesis_hand",
    "mesh_surface",
    "named_surface",
    "path_task",
    "plan",
    "pose_task",
    "regrasp_contacts",
    "regrasp_task",
    "rotation_task",
    "sphere",
    "superquadric",
    "verify",
]
