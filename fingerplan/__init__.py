"""fingerplan: stratified motion and manipulation planning for multi-fingered hands.

The public API of the manipulation layer, in the order data flows through it::

    import fingerplan as fp

    task = fp.rotation_task([1, 1, 1], np.radians(30))          # what to do
    setup = fp.ManipulationSetup()                               # the hand and the object
    plan = fp.plan(task, setup, planner="decomposed")            # a verified plan (or a named error)
    fp.export_plan(plan, "plan.json")                            # JSON, NPZ or CSV
    report = fp.verify(fp.load_plan("plan.json"), setup)         # checked again from the file

The robot-free core (Lie brackets, P. Hall basis, stratified and decomposed planning) is
in [`fingerplan.core`][fingerplan.core]; the hand, object and contact models in [`fingerplan.model`][fingerplan.model].
"""

from fingerplan.errors import (
    FingerplanError,
    GraspUnreachableError,
    InvalidInputError,
    OutOfReachError,
    PathError,
    PlanFileError,
    PlanningError,
    PlanningTimeoutError,
    TransformError,
    UnsupportedShapeError,
    VerificationError,
)
from fingerplan.manipulation.contact_rules import (
    ContactRule,
    GraspRequest,
    SelectedContacts,
    ThesisContacts,
    thesis_contacts,
)
from fingerplan.manipulation.contact_selection import regrasp_contacts, select_contacts
from fingerplan.manipulation.decomposed_planner import plan_decomposed
from fingerplan.manipulation.export import LoadedPlan, export_plan, load_plan
from fingerplan.manipulation.holding import grasp_check, grasp_holds, stable_relocation_order
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.planners import PLANNERS, get_planner, plan
from fingerplan.manipulation.relocation import (
    AxisAligned,
    ConstantDistance,
    FingerPath,
    PathParams,
    PathPiece,
    Straight,
)
from fingerplan.manipulation.semi_stratified import plan_semi_stratified
from fingerplan.manipulation.settings import CostWeights, PlannerSettings, RelocationOrder
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.stratified_planner import plan_fitted_stratified
from fingerplan.manipulation.tasks import ObjectTask, path_task, pose_task, regrasp_task, rotation_task
from fingerplan.manipulation.timing import JointSamples, TimeLaw
from fingerplan.manipulation.trajectory import Phase, PhaseKind
from fingerplan.manipulation.verify import VerificationReport, verify, verify_plan
from fingerplan.model.closure import GraspCheck
from fingerplan.model.contacts import GraspedObject
from fingerplan.model.hand import Hand, load_thesis_hand
from fingerplan.model.meshes import MeshSurface, mesh_surface
from fingerplan.model.objects import named_surface
from fingerplan.model.radial import RadialSurface, superquadric
from fingerplan.model.stability import StabilitySpec
from fingerplan.model.surfaces import ChartSurface, ParametricSurface, Surface, egg, ellipsoid, sphere

__version__ = "0.1.0"

__all__ = [
    "PLANNERS",
    "AxisAligned",
    "ChartSurface",
    "ConstantDistance",
    "ContactRule",
    "CostWeights",
    "FingerPath",
    "FingerplanError",
    "GraspCheck",
    "GraspRequest",
    "GraspUnreachableError",
    "GraspedObject",
    "Hand",
    "InvalidInputError",
    "JointSamples",
    "LoadedPlan",
    "ManipulationPlan",
    "ManipulationSetup",
    "MeshSurface",
    "ObjectTask",
    "OutOfReachError",
    "ParametricSurface",
    "PathError",
    "PathParams",
    "PathPiece",
    "Phase",
    "PhaseKind",
    "PlanFileError",
    "PlannerSettings",
    "PlanningError",
    "PlanningTimeoutError",
    "RadialSurface",
    "RelocationOrder",
    "SelectedContacts",
    "StabilitySpec",
    "Straight",
    "Surface",
    "ThesisContacts",
    "TimeLaw",
    "TransformError",
    "UnsupportedShapeError",
    "VerificationError",
    "VerificationReport",
    "__version__",
    "egg",
    "ellipsoid",
    "export_plan",
    "get_planner",
    "grasp_check",
    "grasp_holds",
    "load_plan",
    "load_thesis_hand",
    "mesh_surface",
    "named_surface",
    "path_task",
    "plan",
    "plan_decomposed",
    "plan_fitted_stratified",
    "plan_semi_stratified",
    "pose_task",
    "regrasp_contacts",
    "regrasp_task",
    "rotation_task",
    "select_contacts",
    "sphere",
    "stable_relocation_order",
    "superquadric",
    "thesis_contacts",
    "verify",
    "verify_plan",
]
