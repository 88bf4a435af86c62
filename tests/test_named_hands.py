"""Hands as users have them: named hands, URDF and MJCF files, fingertips found, columns named by their joints."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import re

import numpy as np
import pinocchio as pin
import pytest
import yaml

from fingerplan.cli import EXIT_INPUT, EXIT_OK, main
from fingerplan.errors import InvalidInputError, ModelError
from fingerplan.manipulation.export import plan_bytes, yaml_number
from fingerplan.manipulation.physical import PhysicalSettings, hand_scene
from fingerplan.manipulation.planners import planner_named
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import rotation_task
from fingerplan.model._description import read_description
from fingerplan.model.hand import THESIS_QUADRANTS, THESIS_TIP_FRAMES, Hand, thesis_hand_urdf
from fingerplan.model.named_hands import NAMED_HANDS, auto_defaults, find_tip_frames, hand_from_spec, load_hand

ALLEGRO = ("allegro-right", "allegro-left")
_INERTIAL = (
    '<inertial><mass value="0.01"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>'
)


def _allegro_installed() -> bool:
    try:
        NAMED_HANDS["allegro-right"].load()
    except ModelError:
        return False
    return True


# Skipped only outside CI: the test extra installs [hands], and CI must run these.
needs_allegro = pytest.mark.skipif(
    not _allegro_installed() and not os.environ.get("CI"), reason="needs the [hands] extra (example-robot-data)"
)


def _tips(text: str) -> tuple[str, ...]:
    described = read_description(text)
    return find_tip_frames(described.model, described.collision)


def test_the_fingertips_are_found_at_the_leaves_of_the_revolute_chains():
    assert _tips(thesis_hand_urdf()) == THESIS_TIP_FRAMES
    # A leaf without a sphere beside the fingertip: the sphere decides.
    pad = '<joint name="f1_pad_fixed" type="fixed"><parent link="f1_link2"/><child link="f1_pad"/></joint>'
    text = thesis_hand_urdf().replace("</robot>", pad + '<link name="f1_pad"/></robot>')
    assert _tips(text) == THESIS_TIP_FRAMES
    # Two spheres on one distal joint: ambiguous, and the error names both and the way out.
    sphere = '<collision><geometry><sphere radius="0.03"/></geometry></collision>'
    text = thesis_hand_urdf().replace("</robot>", pad + f'<link name="f1_pad">{sphere}</link></robot>')
    with pytest.raises(ModelError, match=r"'f1_j3' ends in several leaf links \['f1_pad', 'f1_tip'\].*--tips"):
        _tips(text)


def test_the_leap_hands_fingertips_are_found_and_its_limits_are_its_authors():
    hand = NAMED_HANDS["leap"].load()
    assert _tips(hand.urdf) == hand.tip_frames == ("if_tip", "mf_tip", "rf_tip", "th_tip")
    assert [hand.tip_radius(f.index) for f in hand.fingers] == [0.011] * 4
    # LEAP_Hand_Sim's URDF: 0.95 N m and 8.48 rad/s every joint; the thumb's ranges are
    # its, not MuJoCo Menagerie's (which gives th_axl the range of th_cmc).
    model = hand.model
    assert np.all(model.effortLimit == 0.95) and np.all(model.velocityLimit == 8.48)
    ranges = {
        model.names[j]: (model.lowerPositionLimit[model.idx_qs[j]], model.upperPositionLimit[model.idx_qs[j]])
        for j in range(1, model.njoints)
    }
    assert ranges["th_axl"] == (-0.47, 2.443) and ranges["th_mcp"] == (-1.2, 1.9) and ranges["if_mcp"] == (-0.314, 2.23)
    # Straight, the three fingers lie side by side along the palm's +x, their tips 0.12 m out.
    tips = hand.fingertip_positions(np.zeros(hand.nq))
    assert np.all(tips[:3, 0] > 0.11) and np.allclose(tips[:3, 2], tips[0, 2])


@needs_allegro
@pytest.mark.parametrize("name", ALLEGRO)
def test_the_allegro_fingertips_are_found_in_its_urdf(name):
    hand = NAMED_HANDS[name].load()
    assert set(_tips(hand.urdf.replace("package://", f"{hand.package_dirs[0]}/"))) == set(hand.tip_frames)


@needs_allegro
def test_a_hand_spec_carries_no_path_of_this_machine_and_finds_its_meshes_by_name(tmp_path):
    hand = NAMED_HANDS["allegro-right"].load()
    spec = hand.spec()
    share = hand.package_dirs[0]
    text = json.dumps({k: v for k, v in spec.items() if k != "urdf"})
    assert spec["named"] == "allegro-right" and spec["urdf_path"] == "allegro_right_hand.urdf"
    assert share not in json.dumps(spec) and "/" not in text, text
    rebuilt = hand_from_spec(spec)
    assert rebuilt.package_dirs == (share,) and rebuilt.collision_model.ngeoms == hand.collision_model.ngeoms
    # An older spec stored the planning machine's folders: they are not read; its hash names the hand.
    elsewhere = tmp_path / "elsewhere"
    old = {k: v for k, v in spec.items() if k != "named"} | {"package_dirs": [str(elsewhere)]}
    assert hand_from_spec(old).package_dirs == (share,)
    with pytest.raises(ModelError, match=r"looked for in no folder: name the folder .* \(--package-dir\)"):
        Hand.from_spec(old)  # the stored folders are not read
    # Folders the reader names win; a name that is no hand's is refused.
    assert hand_from_spec(spec, package_dirs=[share]).package_dirs == (share,)
    with pytest.raises(ModelError, match="names the hand 'nobody'"):
        hand_from_spec(spec | {"named": "nobody"})


@needs_allegro
def test_a_hand_file_of_ones_own_rebuilds_on_this_machine_with_its_folders(tmp_path):
    """A URDF file that is no named hand (a copy of the Allegro's, its meshes by package://): its plan-file spec
    names no folder (the reader names them); its spec for this machine's workers does, and rebuilds."""
    allegro = NAMED_HANDS["allegro-right"].load()
    share = allegro.package_dirs[0]
    path = tmp_path / "my_hand.urdf"
    path.write_text(allegro.urdf.replace("<robot", "<!-- my own copy -->\n<robot", 1))
    hand = load_hand(str(path), list(allegro.tip_frames), [share])
    with pytest.raises(ModelError, match="looked for in no folder"):
        hand_from_spec(hand.spec())
    assert hand_from_spec(hand.spec(), package_dirs=[share]).package_dirs == (share,)
    local = hand.spec(local_paths=True)
    assert local["package_dirs"] == [share] and hand_from_spec(local, local_paths=True).nq == hand.nq
    with pytest.raises(ModelError):  # a plan file's folders are not read
        hand_from_spec(local)
    with pytest.raises(ModelError, match="names the hand"):
        hand_from_spec(hand.spec() | {"named": ["x"]})


def test_unknown_hands_and_misplaced_options_are_refused(tmp_path):
    with pytest.raises(InvalidInputError, match=r"unknown hand 'shadow': one of \['allegro-left', 'allegro-right'"):
        load_hand("shadow")
    with pytest.raises(InvalidInputError, match="'thesis' has its own fingertips"):
        load_hand("thesis", tips=["f1_tip"])
    not_a_hand = tmp_path / "hand.urdf"
    not_a_hand.write_text("<html/>")
    with pytest.raises(ModelError, match="not a URDF file"):
        load_hand(not_a_hand)
    assert main(["plan", "--hand", "shadow", "--out", str(tmp_path / "p.json")]) == EXIT_INPUT
    hand_file = tmp_path / "thesis.urdf"
    hand_file.write_text(thesis_hand_urdf())
    with pytest.raises(InvalidInputError, match="tip_radius sets the thesis hand's fingertips"):
        hand_scene(hand_file, PhysicalSettings(tip_radius=0.02))


def test_a_hand_file_gets_a_sphere_where_its_fingertips_meet(tmp_path):
    path = tmp_path / "thesis.urdf"
    path.write_text(thesis_hand_urdf())
    hand = load_hand(path)
    assert hand.tip_frames == THESIS_TIP_FRAMES and hand.quadrants is None
    defaults = auto_defaults(hand)
    tips = hand.fingertip_positions(hand.neutral())
    np.testing.assert_allclose(defaults.position, tips.mean(axis=0), atol=1e-12)
    radius = float(defaults.object.split(":")[1])
    assert radius == pytest.approx(np.mean(np.linalg.norm(tips - tips.mean(axis=0), axis=1)) - 0.03, rel=1e-3)
    setup, centre = hand_scene(path)
    # 500 kg/m^3 times the sphere's volume (its tessellation's, within 1 %).
    assert setup.stability.mass == pytest.approx(500 * 4 / 3 * math.pi * radius**3, rel=1e-2)
    assert centre == defaults.position


def _thesis_with_inertias() -> str:
    """The thesis hand with a small inertia on every link (MuJoCo refuses massless moving bodies)."""
    text = re.sub(r'<link name="([^"]+)"\s*/>', r'<link name="\1"></link>', thesis_hand_urdf())
    return re.sub(r'(<link name="[^"]+">)', r"\1" + _INERTIAL, text)


def test_an_mjcf_made_by_mujoco_from_the_urdf_plans_the_same_task(tmp_path):
    import mujoco  # a test dependency (the [sim] extra): no skip

    urdf = _thesis_with_inertias()
    keep = '<mujoco><compiler fusestatic="false" discardvisual="false"/></mujoco>'
    (tmp_path / "hand.urdf").write_text(re.sub(r"(<robot[^>]*>)", r"\1" + keep, urdf, count=1))
    mujoco.mj_saveLastXML(str(tmp_path / "hand.xml"), mujoco.MjModel.from_xml_path(str(tmp_path / "hand.urdf")))
    from_urdf = Hand(urdf, THESIS_TIP_FRAMES, THESIS_QUADRANTS)
    from_mjcf = Hand(tmp_path / "hand.xml", THESIS_TIP_FRAMES, THESIS_QUADRANTS)
    assert from_mjcf.format == "mjcf" and from_urdf.format == "urdf"
    assert load_hand(tmp_path / "hand.xml").tip_frames == THESIS_TIP_FRAMES
    # A site on a fingertip body (as MuJoCo Menagerie hands have) leaves it a leaf link.
    text = (tmp_path / "hand.xml").read_text()
    assert '<body name="f1_tip" pos="0 0 1">' in text
    (tmp_path / "sited.xml").write_text(
        text.replace('<body name="f1_tip" pos="0 0 1">', '<body name="f1_tip" pos="0 0 1"><site name="f1_pad"/>')
    )
    assert load_hand(tmp_path / "sited.xml").tip_frames == THESIS_TIP_FRAMES
    assert from_mjcf.joint_names == from_urdf.joint_names
    # MuJoCo writes six significant digits (-0.785398 for -0.7853981634).
    np.testing.assert_allclose(from_mjcf.model.lowerPositionLimit, from_urdf.model.lowerPositionLimit, atol=1e-6)
    np.testing.assert_array_equal(from_mjcf.model.effortLimit, from_urdf.model.effortLimit)
    assert [from_mjcf.tip_radius(i) for i in (1, 2, 3, 4)] == [0.03] * 4
    plans = [
        planner_named("decomposed").plan(rotation_task([1, 1, 1], np.radians(4.0)), ManipulationSetup(h))
        for h in (from_urdf, from_mjcf)
    ]
    a, b = plans
    assert a.joints.q.shape == b.joints.q.shape
    np.testing.assert_allclose(b.joints.q, a.joints.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.trajectory.tips_palm(), a.trajectory.tips_palm(), rtol=0, atol=1e-9)
    # The MJCF text is self-contained: the plan's set-up rebuilds the hand from it.
    rebuilt = ManipulationSetup.from_spec(json.loads(json.dumps(b.setup_spec)))
    assert rebuilt.hand.format == "mjcf" and rebuilt.hand.joint_names == from_mjcf.joint_names


def test_an_mjcf_hand_with_meshes_stores_them_relative_and_reads_them_only_where_it_is_told(tmp_path):
    """An MJCF hand whose geometry includes a mesh file: its spec names the mesh relative to the hand's package
    folder (no path of this machine); rebuilt where the reader names that folder, refused elsewhere, and a mesh
    named by an absolute path outside the named folders is not read."""
    import mujoco
    import trimesh

    urdf = _thesis_with_inertias()
    keep = '<mujoco><compiler fusestatic="false" discardvisual="false"/></mujoco>'
    (tmp_path / "hand.urdf").write_text(re.sub(r"(<robot[^>]*>)", r"\1" + keep, urdf, count=1))
    folder = tmp_path / "my_hand"
    (folder / "meshes").mkdir(parents=True)
    mujoco.mj_saveLastXML(str(folder / "hand.xml"), mujoco.MjModel.from_xml_path(str(tmp_path / "hand.urdf")))
    trimesh.creation.box([0.1, 0.1, 0.1]).export(folder / "meshes" / "plate.stl")
    text = (folder / "hand.xml").read_text()
    plate = '<geom type="mesh" mesh="plate" contype="0" conaffinity="0" group="1"/>'
    text = text.replace("<worldbody>", '<asset><mesh name="plate" file="plate.stl"/></asset><worldbody>' + plate, 1)
    text = text.replace("<compiler ", '<compiler meshdir="meshes" ', 1)
    (folder / "hand.xml").write_text(text)
    hand = Hand(folder / "hand.xml", THESIS_TIP_FRAMES, THESIS_QUADRANTS)
    assert hand.package_dirs == (str(folder.resolve()),)
    spec = json.loads(json.dumps(hand.spec()))
    assert 'file="meshes/plate.stl"' in spec["urdf"] and str(tmp_path) not in json.dumps(spec)
    with pytest.raises(ModelError, match="were looked for in no folder: name the folder"):
        hand_from_spec(spec)
    rebuilt = hand_from_spec(spec, package_dirs=[folder])
    assert rebuilt.visual_model.ngeoms == hand.visual_model.ngeoms and rebuilt.nq == hand.nq
    # A spec edited to read a file of this machine by its absolute path: refused, unless that folder is named.
    edited = spec["urdf"].replace('file="meshes/plate.stl"', f'file="{folder / "meshes" / "plate.stl"}"')
    forged = spec | {"urdf": edited, "urdf_sha256": hashlib.sha256(edited.encode()).hexdigest()}
    with pytest.raises(ModelError, match="names a mesh outside its package folders"):
        hand_from_spec(forged, package_dirs=[tmp_path / "elsewhere"])
    assert hand_from_spec(forged, package_dirs=[folder]).nq == hand.nq


def test_an_mjcf_naming_its_meshes_by_absolute_path_keeps_them_relative_to_the_named_folder(tmp_path, capsys):
    """An MJCF written by MuJoCo from a URDF whose package:// paths were made absolute (meshes in another tree, as
    the Allegro's in example-robot-data): with that tree named (--package-dir), the spec names each mesh relative to
    it and rebuilds from it (and its plan replays with it named); unnamed, the package folder is the deepest one
    holding the MJCF and its meshes."""
    import mujoco
    import trimesh

    library = tmp_path / "library" / "meshes"
    library.mkdir(parents=True)
    trimesh.creation.box([0.1, 0.1, 0.1]).export(library / "plate.stl")
    plate = f'<visual><geometry><mesh filename="{library / "plate.stl"}"/></geometry></visual>'
    urdf = re.sub(r'(<link name="palm">)', r"\1" + plate, _thesis_with_inertias(), count=1)
    assert plate in urdf
    keep = '<mujoco><compiler fusestatic="false" discardvisual="false" strippath="false"/></mujoco>'
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "hand.urdf").write_text(re.sub(r"(<robot[^>]*>)", r"\1" + keep, urdf, count=1))
    mjcf = tmp_path / "mine" / "hand.xml"
    mujoco.mj_saveLastXML(str(mjcf), mujoco.MjModel.from_xml_path(str(tmp_path / "mine" / "hand.urdf")))
    assert f'file="{library / "plate.stl"}"' in mjcf.read_text()
    hand = Hand(mjcf, THESIS_TIP_FRAMES, THESIS_QUADRANTS, package_dirs=[tmp_path / "library"])
    spec = json.loads(json.dumps(hand.spec()))
    assert 'file="meshes/plate.stl"' in spec["urdf"] and str(tmp_path) not in json.dumps(spec)
    assert hand_from_spec(spec, package_dirs=[tmp_path / "library"]).visual_model.ngeoms == hand.visual_model.ngeoms
    unnamed = Hand(mjcf, THESIS_TIP_FRAMES, THESIS_QUADRANTS)
    assert unnamed.package_dirs == (str(tmp_path.resolve()),)
    assert 'file="library/meshes/plate.stl"' in unnamed.spec()["urdf"]
    # Its plan file replays in MuJoCo where the folder is named, and says which option is missing where it is not.
    plan = planner_named("decomposed").plan(rotation_task([1, 1, 1], np.radians(4.0)), ManipulationSetup(hand))
    (tmp_path / "plan.json").write_bytes(plan_bytes(plan, ".json"))
    simulate = ["simulate", str(tmp_path / "plan.json"), "--out", str(tmp_path / "sim")]
    assert main(simulate) == EXIT_INPUT
    assert "--package-dir" in capsys.readouterr().err and not (tmp_path / "sim").exists()
    assert main([*simulate, "--package-dir", str(tmp_path / "library")]) == EXIT_OK
    assert json.loads((tmp_path / "sim" / "simulation.json").read_text())["ok"]


def _plan_of(name: str):
    setup, centre = hand_scene(name, PhysicalSettings(mu=0.8))
    task = rotation_task([0, 0, 1], math.radians(2.0), position=centre)
    return planner_named("decomposed").plan(task, setup, PlannerSettings(dt=0.1)), setup


def _check_columns_by_name(plan, hand: Hand) -> None:
    """Every export's columns, read by joint name, give the exported fingertips by forward kinematics."""
    data = json.loads(plan_bytes(plan, ".json"))
    by_name = {n: k for k, n in enumerate(data["joint_names"])}
    q = np.array(data["samples"]["q"])
    tips = np.array(data["samples"]["fingertips_palm"])
    rows = list(csv.reader(io.StringIO(plan_bytes(plan, ".csv").decode())))
    header, body = rows[0], np.array([[float(v) for v in r[4:]] for r in rows[1:]])
    npz = np.load(io.BytesIO(plan_bytes(plan, ".npz")))
    assert list(npz["joint_names"]) == data["joint_names"]
    # The ROS 2 JointTrajectory message: the same names, columns and times.
    ros = yaml.safe_load(plan_bytes(plan, ".yaml"))
    assert ros["joint_names"] == data["joint_names"] and len(ros["points"]) == len(q)
    np.testing.assert_array_equal([p["positions"] for p in ros["points"]], q)
    np.testing.assert_array_equal([p["velocities"] for p in ros["points"]], np.array(data["samples"]["qd"]))
    stamps = [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in ros["points"]]
    np.testing.assert_allclose(stamps, np.array(data["samples"]["t"]) - data["samples"]["t"][0], rtol=0, atol=1e-9)
    worst = 0.0
    for n in range(0, len(q), 7):
        config = pin.neutral(hand.model)
        for j in range(1, hand.model.njoints):
            name = hand.model.names[j]
            config[hand.model.joints[j].idx_q] = q[n, by_name[name]]
            assert body[n, header.index(name) - 4] == q[n, by_name[name]]
            assert npz["q"][n, list(npz["joint_names"]).index(name)] == q[n, by_name[name]]
        worst = max(worst, float(np.abs(hand.fingertip_positions(config) - tips[n]).max()))
    assert worst <= 1e-12


def test_yaml_numbers_read_back_as_the_same_floats():
    for value in (1e-05, -3e-300, 2.0, 0.1, 1e16, -0.0, 5e-324, 123456.789):
        assert yaml.safe_load(yaml_number(value)) == value and isinstance(yaml.safe_load(yaml_number(value)), float)


def test_the_thesis_plans_columns_are_named_by_their_joints():
    plan, setup = _plan_of("thesis")
    _check_columns_by_name(plan, setup.hand)


@needs_allegro
@pytest.mark.parametrize("name", ALLEGRO)
def test_the_allegro_plans_columns_are_named_by_their_joints(name):
    plan, setup = _plan_of(name)
    # Pinocchio orders the Allegro's configuration 0-3, 12-15, 4-7, 8-11: not finger by finger.
    assert setup.hand.joint_names[4] == "joint_12.0"
    _check_columns_by_name(plan, setup.hand)


def test_the_leap_plans_columns_are_named_by_their_joints():
    plan, setup = _plan_of("leap")
    _check_columns_by_name(plan, setup.hand)


@needs_allegro
def test_the_allegro_plans_from_the_command_line_and_verifies_from_its_file(tmp_path, capsys):
    out = tmp_path / "allegro.json"
    args = ["plan", "--hand", "allegro-right", "--angle", "2", "--axis", "0,0,1", "--mu", "0.8", "--rate", "10"]
    assert main([*args, "--out", str(out)]) == EXIT_OK
    assert "verdict                  PASS" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["setup"]["hand"]["tip_frames"] == list(NAMED_HANDS["allegro-right"].load().tip_frames)
    assert data["setup"]["stability"]["mu"] == 0.8
    assert main(["verify", str(out)]) == EXIT_OK


def test_the_hands_command_lists_the_named_hands(capsys):
    assert main(["hands", "--json"]) == EXIT_OK
    rows = {row["name"]: row for row in json.loads(capsys.readouterr().out)}
    assert set(rows) == set(NAMED_HANDS)
    assert rows["thesis"]["fingers"] == 4 and rows["thesis"]["joints"] == 12 and rows["thesis"]["tip_radius_m"] == 0.03


@needs_allegro
def test_a_sweep_takes_the_hand_into_every_task(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "--random", "1", "--angles", "2", "--rate", "10", "--workers", "1", "--hand", "allegro-right"]
    assert main([*args, "--mu", "0.8", "--out", str(out)]) == EXIT_OK
    assert "of 1 tasks verified" in capsys.readouterr().out
    (result,) = [json.loads(p.read_text()) for p in (out / "results").glob("*.json")]
    spec = json.loads(result["task"]["setup"])
    assert spec["hand"]["tip_frames"] == list(NAMED_HANDS["allegro-right"].load().tip_frames)
    assert spec["stability"]["mu"] == 0.8 and result["task"]["position"] == [0.10, 0.0, 0.03]
    tasks = tmp_path / "tasks.jsonl"
    tasks.write_text("")
    assert main(["sweep", "--tasks", str(tasks), "--hand", "allegro-right", "--out", str(out)]) == EXIT_INPUT
    assert "names its hand (field hand)" in capsys.readouterr().err


@pytest.mark.slow
def test_the_demo_turns_a_ball_in_a_real_size_hand(tmp_path, capsys):
    out = tmp_path / "demo"
    assert (
        main(["demo", "--out", str(out), "--planner", "semi", "--angle", "2", "--no-html", "--rate", "10"]) == EXIT_OK
    )
    assert "real size  leap" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    real = summary["real_size"]
    assert real["verified"] is True and real["hand"] == "leap" and real["mu"] == 0.5  # the default friction
    plan = json.loads((out / "plan_leap.json").read_text())
    assert plan["setup"]["hand"]["tip_frames"] == list(NAMED_HANDS["leap"].load().tip_frames)
    assert plan["setup"]["stability"]["mu"] == 0.5
    assert main(["verify", str(out / "plan_leap.json")]) == EXIT_OK


@pytest.mark.slow
def test_the_wide_search_finds_the_leap_a_grasp_that_holds_with_any_finger_lifted():
    """At mu 0.5 no combination near the LEAP's preferred points holds with any one finger lifted.

    The wide search (candidates from each finger's whole grid) finds one; checked here by the
    margin LP (`grasp_check`, not the search's faster `grasp_resists`) for every three-finger
    subset, the full set of limits at the grasp (links, joints, torques), and the contacts
    being where the fingertips are.
    """
    from fingerplan.errors import GraspUnreachableError
    from fingerplan.manipulation.contact_selection import SelectedContacts, select_contacts
    from fingerplan.manipulation.holding import grasp_check
    from fingerplan.manipulation.state import GraspState

    setup, centre = hand_scene("leap")
    assert setup.stability.mu == 0.5
    with pytest.raises(GraspUnreachableError, match="no stable grasp among the candidate contacts"):
        select_contacts(setup, np.eye(3), centre, rule=SelectedContacts(wide=False))
    grasp = select_contacts(setup, np.eye(3), centre)
    pose = pin.SE3(np.eye(3), np.asarray(centre))
    fingers = [f.index for f in setup.hand.fingers]
    for lifted in fingers:
        others = [f for f in fingers if f != lifted]
        check = grasp_check(setup, pose, grasp.fitted[[f - 1 for f in others]], q=grasp.q, fingers=others)
        assert check.holds, (lifted, check.reason)
        assert check.margin >= 1.0
    state = GraspState(np.eye(3), np.asarray(centre), grasp.fitted, grasp.q)
    limits = setup.state_limits()
    assert limits.check(state, kinds=("joint_position", "singularity", "link_object", "link_link")) == []
    for f in setup.hand.fingers:  # each contact is where its fingertip's centre is
        tip = setup.hand.fingertip_position(grasp.q, f.index)
        assert np.linalg.norm(tip - setup.obj.fitted_to_point(grasp.fitted[f.index - 1], pose)) < 1e-9


@pytest.mark.slow
@needs_allegro
def test_the_allegro_regrasps_at_mu_half_keeping_the_thumb_it_cannot_hold_the_ball_without(tmp_path, capsys):
    """`--regrasp {"contacts": "auto"}` on the right Allegro at its defaults (mu 0.5).

    Fingers 1-3 cannot hold the ball alone at the start grasp (the margin LP says so), so the
    auto regrasp keeps the thumb's contact and moves the others; the plan verifies, the
    thumb's fingertip stays where it was at every sample, each other finger lands at least
    the regrasp's shift away, and MuJoCo's replay ends within 1 degree.
    """
    from fingerplan.manipulation.contact_rules import AUTO_CONTACTS, regrasp_targets
    from fingerplan.manipulation.grasp_request import GraspRequest
    from fingerplan.manipulation.holding import grasp_check

    setup, centre = hand_scene("allegro-right")
    pose = pin.SE3(np.eye(3), np.asarray(centre))
    start = AUTO_CONTACTS.grasp(setup, GraspRequest(rotation=np.eye(3), position=np.asarray(centre), may_stay=True))
    alone = grasp_check(setup, pose, start.fitted[:3], q=start.q, fingers=[1, 2, 3])
    assert not alone.holds  # why the thumb must stay
    assert regrasp_targets(setup, AUTO_CONTACTS, np.eye(3), centre).staying == (4,)
    spec, out = tmp_path / "regrasp.json", tmp_path / "plan.json"
    spec.write_text(json.dumps({"contacts": "auto"}))
    assert main(["plan", "--hand", "allegro-right", "--regrasp", str(spec), "--out", str(out)]) == EXIT_OK
    assert "verdict                  PASS" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["task"]["keep"] == [4] and data["setup"]["stability"]["mu"] == 0.5
    tips = np.array(data["samples"]["fingertips_palm"])  # (samples, fingers, 3)
    assert np.max(np.linalg.norm(tips[:, 3] - tips[0, 3], axis=1)) < 1e-9
    shift = 0.15 * setup.length_scale
    assert all(np.linalg.norm(tips[-1, f] - tips[0, f]) >= shift - 1e-9 for f in range(3))
    assert main(["simulate", str(out), "--out", str(tmp_path / "sim"), "--tolerance", "1"]) == EXIT_OK
    replay = json.loads((tmp_path / "sim" / "simulation.json").read_text())
    assert replay["final_orientation_error_deg"] <= 1.0 and not replay["dropped"]


@pytest.mark.slow
@needs_allegro
def test_a_wide_search_that_fails_too_leaves_the_record_of_the_search_that_says_why():
    """The right Allegro at mu 0.5 has no grasp holding with any finger lifted, near its preferred points or wide.

    The error and its record of candidates (``explain()``) are those of the search near the
    preferred points, as without the wide search (which tried more grid points meanwhile).
    """
    from fingerplan.errors import GraspUnreachableError
    from fingerplan.manipulation.contact_selection import SelectedContacts, select_contacts

    setup, centre = hand_scene("allegro-right")
    found = {}
    for wide in (False, True):
        with pytest.raises(GraspUnreachableError) as caught:
            select_contacts(setup, np.eye(3), centre, rule=SelectedContacts(wide=wide))
        found[wide] = (str(caught.value), caught.value.explain())
    assert found[True] == found[False]
    assert "it holds with any one finger lifted, at this pose, from mu 0.66" in found[True][0]
