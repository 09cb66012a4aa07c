"""Rig recognition (celproxy.core.rigs.match_rig): every naming family, by structure, refusals.

The named-family tests rename the joints of one shared CMU clip (string replacement on its ``ROOT`` /
``JOINT`` lines), reorder or add joints, and check that the renamed rig gives the same canonical marker
positions as the original, to 1e-9 m.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import MOCAP

from celproxy.cli import main
from celproxy.core.markers import MARKERS, REQUIRED_MARKERS
from celproxy.core.rigs import match_rig, parse_joint_name, rest_positions
from celproxy.errors import InputError
from celproxy.io.bvh import parse_bvh
from celproxy.io.mocap import read_clip

SRC = MOCAP / "cmu-cgspeed" / "cmu_12_01_walk.bvh"
needs_data = pytest.mark.skipif(not SRC.exists(), reason="shared motion capture not found")

# --- the families: CMU's joints renamed ---------------------------------------------------------

#: CMU cgspeed (MotionBuilder names) joint of a body part and side.
_CMU_SIDED = {"HipJoint": "{S}HipJoint", "Thumb": "{S}Thumb"}
_PARTS = ("HipJoint", "UpLeg", "Leg", "Foot", "ToeBase", "Shoulder", "Arm", "ForeArm", "Hand", "FingerBase",
          "HandIndex1", "Thumb")
_CENTRE = ("Hips", "LowerBack", "Spine", "Spine1", "Neck", "Neck1", "Head")


def _cmu(part: str, side: str) -> str:
    return _CMU_SIDED.get(part, "{Side}" + part).format(S=side, Side="Left" if side == "L" else "Right")


def _family(sides: tuple[str, str], centre: tuple[str, ...], limbs: tuple[str, ...]) -> dict[str, str]:
    """CMU name → family name. ``centre`` follows :data:`_CENTRE`, ``limbs`` :data:`_PARTS` with ``{s}``
    for the family's side word (``sides`` = left, right)."""
    out = dict(zip(_CENTRE, centre))
    for side, word in zip("LR", sides):
        for part, tmpl in zip(_PARTS, limbs):
            out[_cmu(part, side)] = tmpl.format(s=word)
    return out


FAMILIES: dict[str, dict[str, str]] = {
    # HumanIK / MotionBuilder names, without CMU's own signature joints: name rules
    "humanik": _family(("Left", "Right"), ("Hips", "Spine", "Spine1", "Spine2", "Neck", "Neck2", "Head"),
                       ("{s}UpLegRoot", "{s}UpLeg", "{s}Leg", "{s}Foot", "{s}ToeBase", "{s}Shoulder", "{s}Arm",
                        "{s}ForeArm", "{s}Hand", "{s}HandMiddle1", "{s}HandMiddle2", "{s}HandThumb1")),
    "mixamo": {k: "mixamorig:" + v for k, v in _family(
        ("Left", "Right"), ("Hips", "Spine", "Spine1", "Spine2", "Neck", "Neck1", "Head"),
        ("{s}UpLegRoot", "{s}UpLeg", "{s}Leg", "{s}Foot", "{s}ToeBase", "{s}Shoulder", "{s}Arm", "{s}ForeArm",
         "{s}Hand", "{s}HandMiddle1", "{s}HandMiddle2", "{s}HandThumb1")).items()},
    # the rig of issue 14: Hips, Spine, Chest, Neck, Head, Shoulder_L, UpperArm_L, LowerArm_L, Hand_L, ...
    "unity": _family(("L", "R"), ("Hips", "Spine", "Spine_Mid", "Chest", "Neck", "Neck_Upper", "Head"),
                     ("Hip_Root_{s}", "UpperLeg_{s}", "LowerLeg_{s}", "Foot_{s}", "Toes_{s}", "Shoulder_{s}",
                      "UpperArm_{s}", "LowerArm_{s}", "Hand_{s}", "Middle_Proximal_{s}", "Middle_Intermediate_{s}",
                      "Thumb_Proximal_{s}")),
    "unity-prefix": _family(("Left", "Right"), ("Hips", "Spine", "Chest", "UpperChest", "Neck", "NeckUpper", "Head"),
                            ("{s}HipRoot", "{s}UpperLeg", "{s}LowerLeg", "{s}Foot", "{s}Toes", "{s}Shoulder",
                             "{s}UpperArm", "{s}LowerArm", "{s}Hand", "{s}MiddleProximal", "{s}MiddleIntermediate",
                             "{s}ThumbProximal")),
    "unity-underscore": _family(("Left", "Right"), ("Hips", "Spine", "Chest", "UpperChest", "Neck", "Neck_Upper",
                                                    "Head"),
                                ("{s}_HipRoot", "{s}_UpperLeg", "{s}_LowerLeg", "{s}_Foot", "{s}_Toes",
                                 "{s}_Shoulder", "{s}_UpperArm", "{s}_LowerArm", "{s}_Hand", "{s}_MiddleProximal",
                                 "{s}_MiddleIntermediate", "{s}_ThumbProximal")),
    "unreal": _family(("l", "r"), ("pelvis", "spine_01", "spine_02", "spine_03", "neck_01", "neck_02", "head"),
                      ("thigh_root_{s}", "thigh_{s}", "calf_{s}", "foot_{s}", "ball_{s}", "clavicle_{s}",
                       "upperarm_{s}", "lowerarm_{s}", "hand_{s}", "middle_01_{s}", "middle_02_{s}", "thumb_01_{s}")),
    "rigify": _family(("L", "R"), ("DEF-spine", "DEF-spine.001", "DEF-spine.002", "DEF-spine.003", "DEF-spine.004",
                                   "DEF-spine.005", "DEF-spine.006"),
                      ("DEF-pelvis.{s}", "DEF-thigh.{s}", "DEF-shin.{s}", "DEF-foot.{s}", "DEF-toe.{s}",
                       "DEF-shoulder.{s}", "DEF-upper_arm.{s}", "DEF-forearm.{s}", "DEF-hand.{s}",
                       "DEF-f_middle.01.{s}", "DEF-f_middle.02.{s}", "DEF-thumb.01.{s}")),
    # 3ds Max Biped; a BVH name has no spaces, so exporters write Bip01_L_Thigh
    "biped": _family(("L", "R"), ("Bip01_Pelvis", "Bip01_Spine", "Bip01_Spine1", "Bip01_Spine2", "Bip01_Neck",
                                  "Bip01_Neck1", "Bip01_Head"),
                     ("Bip01_{s}_HipRoot", "Bip01_{s}_Thigh", "Bip01_{s}_Calf", "Bip01_{s}_Foot", "Bip01_{s}_Toe0",
                      "Bip01_{s}_Clavicle", "Bip01_{s}_UpperArm", "Bip01_{s}_Forearm", "Bip01_{s}_Hand",
                      "Bip01_{s}_Finger2", "Bip01_{s}_Finger21", "Bip01_{s}_Finger0")),
    # SMPL: L_Collar is the clavicle, L_Shoulder the upper arm, L_Foot the toe, L_Hand the hand's end
    "smpl": _family(("L", "R"), ("Pelvis", "Spine1", "Spine2", "Spine3", "Neck", "Neck2", "Head"),
                    ("{s}_HipRoot", "{s}_Hip", "{s}_Knee", "{s}_Ankle", "{s}_Foot", "{s}_Collar", "{s}_Shoulder",
                     "{s}_Elbow", "{s}_Wrist", "{s}_Hand", "{s}_Index1", "{s}_Thumb1")),
    "cc-base": _family(("L", "R"), ("CC_Base_Hip", "CC_Base_Waist", "CC_Base_Spine01", "CC_Base_Spine02",
                                    "CC_Base_NeckTwist01", "CC_Base_NeckTwist02", "CC_Base_Head"),
                       ("CC_Base_{s}_ThighRoot", "CC_Base_{s}_Thigh", "CC_Base_{s}_Calf", "CC_Base_{s}_Foot",
                        "CC_Base_{s}_ToeBase", "CC_Base_{s}_Clavicle", "CC_Base_{s}_Upperarm", "CC_Base_{s}_Forearm",
                        "CC_Base_{s}_Hand", "CC_Base_{s}_Mid1", "CC_Base_{s}_Mid2", "CC_Base_{s}_Thumb1")),
    "cmu-3dsmax": _family(("Left", "Right"), ("Hips", "lowerback", "Chest", "Chest2", "lowerneck", "Neck", "Head"),
                          ("{s}HipJoint", "{s}Hip", "{s}Knee", "{s}Ankle", "{s}Toe", "{s}Collar", "{s}Shoulder",
                           "{s}Elbow", "{s}Wrist", "{s}hand", "{s}Fingers", "{s}Thumb")),
    # no names at all: the structure alone
    "opaque": {},
}
# CMU 3dsMax writes LHipJoint, lhand, LFingers, LThumb
FAMILIES["cmu-3dsmax"].update({f"{s}HipJoint": f"{s}HipJoint" for s in "LR"})
FAMILIES["cmu-3dsmax"].update({f"{w}FingerBase": f"{s.lower()}hand" for s, w in (("L", "Left"), ("R", "Right"))})
FAMILIES["cmu-3dsmax"].update({f"{w}HandIndex1": f"{s}Fingers" for s, w in (("L", "Left"), ("R", "Right"))})
FAMILIES["cmu-3dsmax"].update({f"{s}Thumb": f"{s}Thumb" for s in "LR"})

#: per family: the profile label, how l_wrist is found, and its joint
EXPECTED = {
    "humanik": ("name-rules", "name rule", "LeftHand"),
    "mixamo": ("mixamo", "profile", "mixamorig:LeftHand"),
    "unity": ("name-rules", "name rule", "Hand_L"),
    "unity-prefix": ("name-rules", "name rule", "LeftHand"),
    "unity-underscore": ("name-rules", "name rule", "Left_Hand"),
    "unreal": ("name-rules", "name rule", "hand_l"),
    "rigify": ("name-rules+structure", "name rule", "DEF-hand.L"),
    "biped": ("name-rules", "name rule", "Bip01_L_Hand"),
    "smpl": ("name-rules", "name rule", "L_Wrist"),
    "cc-base": ("cc-base", "profile", "CC_Base_L_Hand"),
    "cmu-3dsmax": ("cmu-3dsmax", "profile", "LeftWrist"),
    "opaque": ("structure", "structure", None),
}


def _rename(text: str, mapping: dict[str, str] | None) -> str:
    """Rename joints on the ROOT/JOINT lines; with ``mapping`` empty, every joint becomes ``joint_NN``."""
    head, motion = text.split("MOTION", 1)
    counter = iter(range(10_000))

    def sub(m: re.Match) -> str:
        old = m.group(2)
        new = mapping.get(old, old) if mapping else f"joint_{next(counter):02d}"
        return f"{m.group(1)}{new}"

    return re.sub(r"^(\s*(?:ROOT|JOINT)\s+)(\S+)", sub, head, flags=re.MULTILINE) + "MOTION" + motion


# --- a small tree writer, to reorder children and add joints -------------------------------------


def _tree(text: str):
    """Nodes {name, offset, channels, columns (F, n), end, children} of a BVH text, and its frame time."""
    joints, values, frame_time = parse_bvh(text)
    nodes, col = [], 0
    for j in joints:
        n = len(j.channels)
        nodes.append({"name": j.name, "offset": j.offset.copy(), "channels": list(j.channels),
                      "columns": values[:, col:col + n], "end": j.end, "children": []})
        col += n
        if j.parent >= 0:
            nodes[j.parent]["children"].append(nodes[-1])
    return nodes[0], values.shape[0], frame_time


def _find(node, name):
    if node["name"] == name:
        return node
    for c in node["children"]:
        if (hit := _find(c, name)) is not None:
            return hit
    return None


def _parent_of(node, child):
    for c in node["children"]:
        if c is child:
            return node
        if (hit := _parent_of(c, child)) is not None:
            return hit
    return None


def _new_joint(name, offset, frames, children=()):
    return {"name": name, "offset": np.asarray(offset, float), "channels": ["Zrotation", "Xrotation", "Yrotation"],
            "columns": np.zeros((frames, 3)), "end": False, "children": list(children)}


def _write(root, frames: int, frame_time: float) -> str:
    lines, cols = ["HIERARCHY"], []

    def emit(n, depth):
        ind = "  " * depth
        if n["end"]:
            lines.extend([f"{ind}End Site", f"{ind}{{", f"{ind}  OFFSET " + " ".join(map(repr, n["offset"].tolist())),
                          f"{ind}}}"])
            return
        lines.append(("ROOT " if depth == 0 else f"{ind}JOINT ") + n["name"])
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET " + " ".join(map(repr, n["offset"].tolist())))
        lines.append(f"{ind}  CHANNELS {len(n['channels'])} " + " ".join(n["channels"]))
        cols.append(n["columns"])
        for c in n["children"]:
            emit(c, depth + 1)
        if not n["children"]:
            lines.extend([f"{ind}  End Site", f"{ind}  {{", f"{ind}    OFFSET 0 0 0", f"{ind}  }}"])
        lines.append(f"{ind}}}")

    emit(root, 0)
    data = np.concatenate(cols, axis=1)
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time!r}"]
    lines += [" ".join(map(repr, row.tolist())) for row in data]
    return "\n".join(lines) + "\n"


def _reordered(text: str, parents: tuple[str, ...]) -> str:
    root, F, ft = _tree(text)
    for name in parents:
        _find(root, name)["children"].reverse()
    return _write(root, F, ft)


def _with_extras(text: str, extras) -> str:
    """Add joints: ("leaf", parent, name, offset) or ("between", parent, child, name, fraction), the
    joint inserted between parent and child at ``fraction`` of the child's offset (positions kept)."""
    root, F, ft = _tree(text)
    for e in extras:
        if e[0] == "leaf":
            _, parent, name, offset = e
            _find(root, parent)["children"].append(_new_joint(name, offset, F))
        else:
            _, parent, child, name, frac = e
            c = _find(_find(root, parent), child)
            p = _parent_of(root, c)  # the child's own parent (a joint inserted before may sit between)
            k = next(i for i, x in enumerate(p["children"]) if x is c)
            mid = _new_joint(name, c["offset"] * frac, F, [c])
            c["offset"] = c["offset"] * (1.0 - frac)
            p["children"][k] = mid
    return _write(root, F, ft)


# --- helpers --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def original():
    return read_clip(SRC)


def _same_markers(clip, original, tol=1e-9):
    a, b = clip.markers(), original.markers()
    assert a.shape == b.shape, (clip.profile.markers, original.profile.markers)
    for m in MARKERS:
        i, k = clip.profile.markers.index(m), original.profile.markers.index(m)
        err = float(np.abs(a[:, i] - b[:, k]).max())
        assert err <= tol, f"{m}: {clip.motion.skeleton.names[clip.profile.joint_of(m)]} is {err:.3g} m off"


def _info(path) -> dict:
    r = CliRunner().invoke(main, ["info", str(path), "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.output)


# --- the families ---------------------------------------------------------------------------------


@needs_data
@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_family_maps_the_same_markers(family, original, tmp_path):
    p = tmp_path / f"{family}.bvh"
    p.write_text(_rename(SRC.read_text(), FAMILIES[family]))
    clip = read_clip(p)
    _same_markers(clip, original)
    label, how, wrist = EXPECTED[family]
    assert clip.profile.profile == label
    assert clip.profile.how_of("l_wrist") == how
    if wrist is not None:
        assert clip.motion.skeleton.names[clip.profile.joint_of("l_wrist")] == wrist
    assert clip.profile.doubts == ()
    assert clip.profile.structure.startswith("2 leg chains") and "2 arm chains" in clip.profile.structure
    d = _info(p)  # celproxy info shows the mapping, how each marker was found and the doubts
    assert d["profile"] == label and d["markers_unmapped"] == [] and d["rig_doubts"] == []
    assert set(d["markers"]) == set(MARKERS) and d["markers_how"]["l_wrist"] == how
    if wrist is not None:
        assert d["markers"]["l_wrist"] == wrist


@needs_data
def test_the_issue_rig_needs_no_map(tmp_path):
    """Hips, Spine, Chest, Neck, Head, Shoulder_L, UpperArm_L, LowerArm_L, Hand_L, UpperLeg_L, ..."""
    p = tmp_path / "unity.bvh"
    p.write_text(_rename(SRC.read_text(), FAMILIES["unity"]))
    clip = read_clip(p)
    names = clip.motion.skeleton.names
    got = {m: names[j] for m, j in zip(clip.profile.markers, clip.profile.joints)}
    assert {k: got[k] for k in ("pelvis", "chest", "neck", "head", "l_shoulder", "l_elbow", "l_wrist", "l_hip",
                                "l_knee", "l_ankle", "l_toe", "r_shoulder")} == {
        "pelvis": "Hips", "chest": "Chest", "neck": "Neck", "head": "Head", "l_shoulder": "UpperArm_L",
        "l_elbow": "LowerArm_L", "l_wrist": "Hand_L", "l_hip": "UpperLeg_L", "l_knee": "LowerLeg_L",
        "l_ankle": "Foot_L", "l_toe": "Toes_L", "r_shoulder": "UpperArm_R"}
    r = CliRunner().invoke(main, ["info", str(p)])
    assert r.exit_code == 0 and "l_wrist=Hand_L" in r.output and "markers how" in r.output


@needs_data
def test_markers_map_still_overrides(tmp_path):
    p = tmp_path / "unity.bvh"
    p.write_text(_rename(SRC.read_text(), FAMILIES["unity"]))
    clip = read_clip(p, markers_map={"l_hand": "Middle_Intermediate_L", "spine": "Spine"})
    names = clip.motion.skeleton.names
    assert names[clip.profile.joint_of("l_hand")] == "Middle_Intermediate_L"
    assert clip.profile.how_of("l_hand") == "override" and clip.profile.how_of("spine") == "override"
    assert clip.profile.how_of("l_wrist") == "name rule" and clip.profile.profile.endswith("+map")


@needs_data
@pytest.mark.parametrize("family", ["cmu", "unreal", "opaque"])
def test_children_in_another_order(family, original, tmp_path):
    fam = FAMILIES.get(family, {"Hips": "Hips"})
    text = _rename(SRC.read_text(), fam)
    name = (lambda n: n) if family == "cmu" else (lambda n: fam.get(n, n))
    if family == "opaque":
        parents = ("joint_00", "joint_14", "joint_18")  # Hips, Spine1 and LeftHand, numbered in file order
    else:
        parents = tuple(name(n) for n in ("Hips", "Spine1", "LeftHand", "RightHand"))
    p = tmp_path / "reordered.bvh"
    p.write_text(_reordered(text, parents))
    first = [ln.split()[1] for ln in p.read_text().splitlines() if ln.strip().startswith(("ROOT", "JOINT"))][:3]
    assert first != [ln.split()[1] for ln in text.splitlines() if ln.strip().startswith(("ROOT", "JOINT"))][:3]
    clip = read_clip(p)
    _same_markers(clip, original)
    assert clip.profile.doubts == ()


_CMU_EXTRAS = [
    ("between", "LeftArm", "LeftForeArm", "LeftArmRoll", 0.0),  # a zero-offset roll joint on the chain
    ("between", "RightForeArm", "RightHand", "RightForeArmRoll", 0.0),
    ("leaf", "LeftArm", "LeftArmTwist", (2.4, 0.0, 0.0)),  # twist bones beside the main chain
    ("leaf", "LeftForeArm", "LeftForeArmTwist", (1.3, 0.0, 0.0)),
    ("leaf", "LeftUpLeg", "LeftUpLegTwist", (1.0, -2.8, 0.0)),
    ("leaf", "LeftHand", "LeftHandRing1", (0.7, 0.0, -0.2)),  # fingers
    ("leaf", "LeftHand", "LeftHandPinky1", (0.6, 0.0, -0.35)),
    ("leaf", "RightHand", "RightHandRing1", (-0.7, 0.0, -0.2)),
    ("leaf", "LeftToeBase", "LeftToe_End", (0.0, 0.0, 1.0)),  # end joints
    ("leaf", "Head", "HeadTop_End", (0.0, 1.8, 0.0)),
    ("leaf", "Spine1", "LeftBreast", (1.0, -0.5, 1.5)),
]


@needs_data
@pytest.mark.parametrize("family", ["cmu", "unity", "unreal", "rigify", "opaque"])
def test_extra_twist_roll_finger_and_end_joints(family, original, tmp_path):
    fam = FAMILIES.get(family, {})
    rn = (lambda n: n) if family in ("cmu", "opaque") else (lambda n: fam.get(n, n))
    extras = []
    for e in _CMU_EXTRAS:
        if e[0] == "leaf":
            extras.append(("leaf", rn(e[1]), rn(e[2]) if family in ("cmu", "opaque") else e[2] + "_x", e[3]))
        else:
            extras.append(("between", rn(e[1]), rn(e[2]), e[3] + "_x" if family not in ("cmu", "opaque") else e[3],
                           e[4]))
    if family == "rigify":  # Rigify splits its limb bones in two: DEF-upper_arm.L.001 at the middle
        extras += [("between", rn(a), rn(b), fam[a] + ".001", 0.5)
                   for a, b in (("LeftArm", "LeftForeArm"), ("LeftForeArm", "LeftHand"), ("LeftUpLeg", "LeftLeg"),
                                ("LeftLeg", "LeftFoot"), ("RightArm", "RightForeArm"), ("RightUpLeg", "RightLeg"))]
    text = SRC.read_text() if family in ("cmu", "opaque") else _rename(SRC.read_text(), fam)
    text = _with_extras(text, extras)
    if family == "opaque":
        text = _rename(text, {})
    p = tmp_path / "extras.bvh"
    p.write_text(text)
    clip = read_clip(p)
    assert clip.motion.skeleton.n_joints > original.motion.skeleton.n_joints + len(_CMU_EXTRAS) - 1
    _same_markers(clip, original)
    assert clip.profile.doubts == ()


@needs_data
def test_names_that_say_left_on_the_right_are_doubted(original, tmp_path):
    """Left and right swapped in every name: the geometry decides, and says so."""
    swap = {}
    for part in _PARTS:
        swap[_cmu(part, "L")], swap[_cmu(part, "R")] = _cmu(part, "R"), _cmu(part, "L")
    p = tmp_path / "swapped.bvh"
    p.write_text(_rename(SRC.read_text(), swap))
    clip = read_clip(p)
    _same_markers(clip, original)
    doubts = " | ".join(clip.profile.doubts)
    assert ("the joints named as the right leg (RightUpLeg, RightLeg, RightFoot, RightToeBase) lie on the "
            "character's left (it faces +z); used as its left leg") in doubts
    assert "named as the left arm (LeftArm, LeftForeArm, LeftHand, LeftFingerBase) lie on the character's right" in doubts
    assert clip.motion.skeleton.names[clip.profile.joint_of("l_wrist")] == "RightHand"
    d = _info(p)
    assert d["rig_doubts"] == list(clip.profile.doubts) and d["markers"]["l_wrist"] == "RightHand"


@needs_data
def test_every_shared_clip_matches_without_doubt():
    from conftest import all_bvh

    for path in all_bvh():
        clip = read_clip(path)
        assert clip.profile.doubts == (), (path.name, clip.profile.doubts)
        assert set(clip.profile.how) == {"profile"}, path.name


# --- non-humanoids --------------------------------------------------------------------------------


def _creature(limbs) -> str:
    """A BVH text: a root at 1 m with chains given as (parent, [(name, offset), ...])."""
    root = _new_joint("root", (0.0, 1.0, 0.0), 2)
    root["channels"] = ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"]
    root["columns"] = np.tile([0.0, 1.0, 0.0, 0.0, 0.0, 0.0], (2, 1))
    for parent, chain in limbs:
        node = _find(root, parent)
        for name, off in chain:
            child = _new_joint(name, off, 2)
            node["children"].append(child)
            node = child
        node["children"].append({"name": name + "_end", "offset": np.array(chain[-1][1]) * 0.3, "channels": [],
                                 "columns": np.zeros((2, 0)), "end": True, "children": []})
    return _write(root, 2, 1 / 30)


def _leg(prefix, x, z=0.0):
    return [(f"{prefix}_1", (x, -0.05, z)), (f"{prefix}_2", (0.0, -0.45, 0.0)), (f"{prefix}_3", (0.0, -0.42, 0.0)),
            (f"{prefix}_4", (0.0, -0.05, 0.12))]


def _arm(prefix, x, y=0.0):
    return [(f"{prefix}_1", (0.15 * x, y, 0.0)), (f"{prefix}_2", (0.3 * x, 0.0, 0.0)), (f"{prefix}_3", (0.27 * x, 0.0, 0.0)),
            (f"{prefix}_4", (0.08 * x, 0.0, 0.0))]


QUADRUPED = [
    ("root", _leg("hind_l", 0.15)), ("root", _leg("hind_r", -0.15)),
    ("root", [("back_1", (0.0, 0.0, 0.4)), ("back_2", (0.0, 0.0, 0.4))]),
    ("back_2", _leg("fore_l", 0.15)), ("back_2", _leg("fore_r", -0.15)),
    ("back_2", [("neck_1", (0.0, 0.15, 0.15)), ("skull", (0.0, 0.1, 0.15))]),
    ("root", [("tail_1", (0.0, 0.0, -0.2)), ("tail_2", (0.0, 0.0, -0.2)), ("tail_3", (0.0, 0.0, -0.2))]),
]
SIX_ARMS = [
    ("root", _leg("leg_l", 0.1)), ("root", _leg("leg_r", -0.1)),
    ("root", [("torso_1", (0.0, 0.25, 0.0)), ("torso_2", (0.0, 0.25, 0.0))]),
    *[("torso_2", _arm(f"arm{k}{s}", x, -0.08 * k)) for k in range(3) for s, x in (("l", 1), ("r", -1))],
    ("torso_2", [("neck_1", (0.0, 0.1, 0.0)), ("skull", (0.0, 0.15, 0.0))]),
]
# names that say nothing of the bones (leg_l_1 .. leg_l_4 name a limb; a part naming three joints of a
# side is not used)
HUMANOID = [
    ("root", _leg("leg_l", 0.1)), ("root", _leg("leg_r", -0.1)),
    ("root", [("trunk_1", (0.0, 0.25, 0.0)), ("trunk_2", (0.0, 0.25, 0.0))]),
    ("trunk_2", _arm("arm_l", 1)), ("trunk_2", _arm("arm_r", -1)),
    ("trunk_2", [("nape", (0.0, 0.1, 0.0)), ("skull", (0.0, 0.15, 0.0))]),
]


@pytest.mark.parametrize("limbs, found", [
    (QUADRUPED, r"not a humanoid rig: found 4 leg chains \(hind_l_1, hind_r_1, fore_l_1, fore_r_1\), 1 arm chain "
                r"\(tail_1\);"),
    (SIX_ARMS, r"not a humanoid rig: found 2 leg chains \(leg_l_1, leg_r_1\), 6 arm chains \(arm0l_1, "),
])
def test_non_humanoids_are_refused(tmp_path, limbs, found):
    p = tmp_path / "creature.bvh"
    p.write_text(_creature(limbs))
    with pytest.raises(InputError, match=found) as exc:
        read_clip(p)
    assert exc.value.source == str(p)
    d = json.loads(CliRunner().invoke(main, ["info", str(p), "--json"]).output)
    assert d["profile"] is None and re.search(found, d["profile_error"])


def test_non_humanoid_with_humanoid_names_is_refused():
    """Names that map every marker do not make a four-legged rig a humanoid."""
    text = _creature(QUADRUPED)
    joints, _, _ = parse_bvh(text)
    names = {"root": "Hips", "back_2": "Spine2", "neck_1": "Neck", "skull": "Head"}
    for side, word in (("l", "Left"), ("r", "Right")):
        names.update({f"fore_{side}_2": f"{word}Arm", f"fore_{side}_3": f"{word}ForeArm", f"fore_{side}_4": f"{word}Hand",
                      f"hind_{side}_2": f"{word}UpLeg", f"hind_{side}_3": f"{word}Leg", f"hind_{side}_4": f"{word}Foot"})
    jn = [names.get(j.name, j.name) for j in joints]
    parents = np.array([j.parent for j in joints])
    rest = rest_positions(parents, np.stack([j.offset for j in joints]))
    ends = np.array([j.end for j in joints])
    with pytest.raises(InputError, match="found 4 leg chains"):
        match_rig(jn, parents, rest, end_sites=ends, source="dog.bvh")
    # a markers map that gives every required marker uses it anyway, with the doubt
    full = {m: jn[match_rig(jn).joint_of(m)] for m in REQUIRED_MARKERS}
    got = match_rig(jn, parents, rest, full, end_sites=ends)
    assert any("not a humanoid by its structure: found 4 leg chains" in d for d in got.doubts)
    assert {got.how_of(m) for m in REQUIRED_MARKERS} == {"override"}


def test_a_synthetic_humanoid_by_structure_alone(tmp_path):
    p = tmp_path / "figure.bvh"
    p.write_text(_creature(HUMANOID))
    clip = read_clip(p, units="m")
    names = clip.motion.skeleton.names
    got = {m: names[j] for m, j in zip(clip.profile.markers, clip.profile.joints)}
    assert clip.profile.profile == "structure" and set(clip.profile.how) == {"structure"}
    # the feet point +Z: the character's left is +X, where leg_l and arm_l are
    # a joint sits at the end of its offset: leg_l_1 at the hip, arm_l_1 at the shoulder (the clavicle
    # is the bone from the trunk to it)
    assert [got[f"l_{m}"] for m in ("hip", "knee", "ankle", "toe")] == ["leg_l_1", "leg_l_2", "leg_l_3", "leg_l_4"]
    assert [got[f"r_{m}"] for m in ("shoulder", "elbow", "wrist", "hand")] == ["arm_r_1", "arm_r_2", "arm_r_3", "arm_r_4"]
    assert got["pelvis"] == "root" and got["chest"] == "trunk_2" and got["neck"] == "nape" and got["head"] == "skull"
    assert got["spine"] == "trunk_1"
    assert clip.profile.doubts == ()


def test_unknown_rig_names_what_its_structure_shows():
    parents = np.arange(-1, 9)
    rest = np.cumsum(np.tile([0.0, 0.1, 0.0], (10, 1)), axis=0)
    with pytest.raises(InputError, match=r"unknown rig: could not map markers pelvis, .*joints seen: j0, j1"):
        match_rig([f"j{i}" for i in range(10)], parents, rest)


# --- name rules -----------------------------------------------------------------------------------


@pytest.mark.parametrize("name, side, part, numbers", [
    ("mixamorig:LeftForeArm", "l", "forearm", ()),
    ("mixamorig1:RightHandIndex1", "r", "handindex", (1,)),
    ("UpperArm_L", "l", "upperarm", ()),
    ("Left_UpperArm", "l", "upperarm", ()),
    ("upperarm_twist_01_l", "l", "upperarmtwist", (1,)),
    ("DEF-upper_arm.L.001", "l", "upperarm", (1,)),
    ("DEF-spine.003", None, "spine", (3,)),
    ("Bip01 L UpperArm", "l", "upperarm", ()),
    ("Bip01 Pelvis", None, "pelvis", ()),
    ("Bip01_R_Toe0", "r", "toe", (0,)),
    ("CC_Base_L_Upperarm", "l", "upperarm", ()),
    ("L_Collar", "l", "collar", ()),
    ("LThumb", "l", "thumb", ()),
    ("LHipJoint", "l", "hipjoint", ()),
    ("HeadTop_End", None, "headtopend", ()),
    ("thigh_r", "r", "thigh", ()),
])
def test_joint_names_are_split(name, side, part, numbers):
    jn = parse_joint_name(name)
    assert (jn.side, jn.part, jn.numbers) == (side, part, numbers)


def test_name_rules_without_a_skeleton():
    """SMPL: L_Shoulder is the upper arm (there is no L_Arm), L_Collar the clavicle; L_Foot the toe."""
    names = ["Pelvis", "L_Hip", "L_Knee", "L_Ankle", "L_Foot", "R_Hip", "R_Knee", "R_Ankle", "R_Foot", "Spine1",
             "Spine2", "Spine3", "Neck", "Head", "L_Collar", "L_Shoulder", "L_Elbow", "L_Wrist", "L_Hand",
             "R_Collar", "R_Shoulder", "R_Elbow", "R_Wrist", "R_Hand"]
    parents = [-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 12, 11, 14, 15, 16, 17, 11, 19, 20, 21, 22]
    m = match_rig(names, np.array(parents))
    got = {k: names[j] for k, j in zip(m.markers, m.joints)}
    assert got["l_shoulder"] == "L_Shoulder" and got["l_wrist"] == "L_Wrist" and got["l_hand"] == "L_Hand"
    assert got["l_ankle"] == "L_Ankle" and got["l_toe"] == "L_Foot" and got["chest"] == "Spine3"
    assert got["pelvis"] == "Pelvis" and got["neck"] == "Neck" and set(m.how) == {"name rule"}
    assert m.missing == () and m.structure == ""
