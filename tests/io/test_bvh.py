"""BVH loading on every real file, conventions, round trips, and an independent reader."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MOCAP, all_bvh, needs_mocap

from celproxy.core.markers import detect_profile
from celproxy.errors import InputError
from celproxy.io.bvh import format_bvh, parse_bvh, read_bvh, write_bvh
from celproxy.io.mocap import read_clip

BVH_FILES = all_bvh()


@pytest.fixture(scope="module", params=BVH_FILES, ids=lambda p: p.name)
def clip(request):
    return read_clip(request.param)


def test_every_file_maps_every_canonical_marker(clip):
    assert clip.profile.missing == ()
    assert clip.markers().shape == (clip.motion.n_frames, 21, 3)
    assert np.isfinite(clip.markers()).all()


def test_bone_lengths_constant_over_time(clip):
    pos = clip.motion.joint_positions()
    skel = clip.motion.skeleton
    assert clip.motion.joint_translations is None  # none of the shared files animates non-root offsets
    child = np.arange(1, skel.n_joints)
    lengths = np.linalg.norm(pos[:, child] - pos[:, skel.parents[child]], axis=-1)
    np.testing.assert_allclose(lengths, np.broadcast_to(skel.bone_lengths()[child], lengths.shape), atol=1e-9)


def test_standing_height_plausible(clip):
    mk = clip.markers()
    names = clip.profile.markers
    head = mk[:, names.index("head"), 1]
    assert 1.2 < np.median(head) < 2.0, f"{clip.name}: head joint at {np.median(head):.2f} m"


def test_feet_near_a_ground_plane(clip):
    mk = clip.markers()
    names = clip.profile.markers
    feet = [names.index(m) for m in ("l_ankle", "r_ankle", "l_toe", "r_toe")]
    lowest = mk[:, feet, 1].min(axis=1)  # per frame, metres above y = 0
    assert -0.05 < lowest.min() < 0.15, f"{clip.name}: lowest foot point {lowest.min():.3f} m"
    # most of the time a foot is on (or near) the floor, jumps included. Not for the Rokoko dance: an
    # inertial suit's root drifts upwards (its feet float 0.15-0.5 m up for most of the clip).
    if clip.profile.profile != "rokoko":
        assert np.mean(lowest < lowest.min() + 0.15) > 0.6


def test_figure_upright_y_up(clip):
    mk = clip.markers()
    names = clip.profile.markers
    up = mk[:, names.index("head")] - mk[:, names.index("pelvis")]
    assert np.median(up[:, 1]) > 0.3


def test_round_trip_write_read(clip, tmp_path):
    path = tmp_path / "rt.bvh"
    write_bvh(clip.motion, path)
    back, info = read_bvh(path)
    assert back.skeleton.names == clip.motion.skeleton.names
    assert info.units == "m" and info.up_axis == "+y"
    np.testing.assert_allclose(back.joint_positions(), clip.motion.joint_positions(), atol=1e-5)
    assert back.fps == pytest.approx(clip.motion.fps, rel=1e-6)


@needs_mocap
def test_frame_times_as_given():
    m, info = read_bvh(MOCAP / "animated-drawings" / "fair1" / "wave_hello.bvh")
    assert info.frame_time == 0.008342
    assert m.fps == pytest.approx(1 / 0.008342)
    m, _ = read_bvh(MOCAP / "cmu-cc" / "cmu_07_03_walk.bvh")
    assert m.fps == pytest.approx(1 / 0.016667)


@needs_mocap
def test_units_found():
    cases = {
        "cmu-cgspeed/cmu_12_01_walk.bvh": "cmu",
        "cmu-cc/cmu_07_03_walk.bvh": "cm",
        "animated-drawings/rokoko/jesse_dance.bvh": "cm",
        "animated-drawings/cmu1/jumping_jacks.bvh": "cmu",
    }
    for rel, unit in cases.items():
        _, info = read_bvh(MOCAP / rel)
        assert info.units == unit, rel


@needs_mocap
def test_zup_file_turned_y_up():
    _, info = read_bvh(MOCAP / "animated-drawings" / "fair1" / "dab.bvh")
    assert info.up_axis == "+z"


@needs_mocap
def test_translation_conventions_detected():
    _, cc = read_bvh(MOCAP / "cmu-cc" / "cmu_07_03_walk.bvh")
    _, rk = read_bvh(MOCAP / "animated-drawings" / "rokoko" / "jesse_dance.bvh")
    assert cc.translation_modes == {"CC_Base_Hip": "add"}  # root OFFSET (0, 105.2, 0) + channels
    assert rk.translation_modes == {"Hips": "replace"}  # channels are the absolute position
    # with 'add', the CC pelvis stands at hip height; with 'replace' it would sit on the floor
    m, _ = read_bvh(MOCAP / "cmu-cc" / "cmu_07_03_walk.bvh")
    assert 0.8 < m.root_translation[:, 1].mean() < 1.2
    m, _ = read_bvh(MOCAP / "animated-drawings" / "rokoko" / "jesse_dance.bvh")
    assert 0.6 < np.median(m.root_translation[:, 1]) < 1.2


@needs_mocap
def test_profiles_detected():
    expected = {
        "cmu-cgspeed/cmu_12_01_walk.bvh": "cmu-motionbuilder",
        "cmu-cgspeed/cmu_131_01_mj_start_walk_stop.bvh": "cmu-3dsmax",
        "cmu-cc/cmu_06_01_walk.bvh": "cc-base",
        "animated-drawings/fair1/zombie.bvh": "animated-drawings-fair1",
        "animated-drawings/rokoko/jesse_dance.bvh": "rokoko",
    }
    for rel, name in expected.items():
        assert read_clip(MOCAP / rel).profile.profile == name, rel


@needs_mocap
def test_independent_reader_agrees(tmp_path):
    """The `bvh` package (20tab) reads the same channel values, and reads what we write."""
    bvh = pytest.importorskip("bvh")
    src = MOCAP / "cmu-cgspeed" / "cmu_131_03_mj_start_hop_stop.bvh"
    text = src.read_text()
    joints, values, frame_time = parse_bvh(text, str(src))
    theirs = bvh.Bvh(text)
    assert theirs.nframes == values.shape[0]
    assert theirs.frame_time == pytest.approx(frame_time)
    np.testing.assert_allclose(np.array(theirs.frames, dtype=float), values)
    assert [j.name for j in joints if not j.end] == theirs.get_joints_names()

    clip = read_clip(MOCAP / "cmu-cc" / "cmu_07_12_brisk_walk.bvh")
    out = tmp_path / "w.bvh"
    write_bvh(clip.motion, out, order="ZXY")
    other = bvh.Bvh(out.read_text())
    names = [n for n, e in zip(clip.motion.skeleton.names, clip.motion.skeleton.end_sites) if not e]
    assert other.get_joints_names() == names
    # their Euler angles for a joint rebuild our rotation matrices
    from scipy.spatial.transform import Rotation

    j = clip.motion.skeleton.index("CC_Base_L_Forearm")
    ang = np.array(other.frames_joint_channels("CC_Base_L_Forearm", ["Zrotation", "Xrotation", "Yrotation"]), float)
    R = Rotation.from_euler("ZXY", ang, degrees=True).as_matrix()
    np.testing.assert_allclose(R, clip.motion.rotations[:, j], atol=1e-5)


# --- conventions on small hand-written files -----------------------------------------------------

HEADER = """HIERARCHY
ROOT Hips
{{
  OFFSET {root_offset}
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {{
    OFFSET 0 10 0
    CHANNELS {chest_channels}
    End Site
    {{
      OFFSET 0 5 0
    }}
  }}
}}
MOTION
Frames: {n}
Frame Time: 0.1
"""


def _small(root_offset="0 0 0", chest_channels="3 Zrotation Xrotation Yrotation", rows=("0 90 0 0 0 0 0 0 0",)):
    return HEADER.format(root_offset=root_offset, chest_channels=chest_channels, n=len(rows)) + "\n".join(rows) + "\n"


def test_small_file_forward_kinematics(tmp_path):
    p = tmp_path / "s.bvh"
    # rotate the chest 90° about Z: the end site (0, 5, 0) goes to (-5, 0, 0) from the chest
    p.write_text(_small(rows=("0 90 0 0 0 0 90 0 0",)))
    m, info = read_bvh(p, units="cm", up="+y")
    pos = m.joint_positions()[0]
    np.testing.assert_allclose(pos[0], [0, 0.9, 0], atol=1e-12)
    np.testing.assert_allclose(pos[1], [0, 1.0, 0], atol=1e-12)
    np.testing.assert_allclose(pos[2], [-0.05, 1.0, 0], atol=1e-12)


def test_euler_wrap_around_is_harmless(tmp_path):
    p = tmp_path / "w.bvh"
    p.write_text(_small(rows=("0 90 0 179.5 0 0 0 0 0", "0 90 0 -179.5 0 0 0 0 0")))
    m, _ = read_bvh(p, units="cm", up="+y")
    pos = m.joint_positions()
    assert np.linalg.norm(pos[1] - pos[0], axis=-1).max() < 0.01  # 1° apart, not 359°
    back = format_bvh(m)
    last = back.strip().splitlines()[-2:]
    z = [float(r.split()[3]) for r in last]
    assert abs(z[1] - z[0]) < 2.0  # written unwrapped


def test_six_channels_replace_offset(tmp_path):
    p = tmp_path / "r.bvh"
    # the chest's position channels repeat its OFFSET (0 10 0): they replace it, not add to it
    p.write_text(_small(chest_channels="6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
                        rows=("0 90 0 0 0 0 0 10 0 0 0 0", "0 90 0 0 0 0 0 12 0 0 0 0")))
    m, info = read_bvh(p, units="cm", up="+y")
    assert info.translation_modes["Chest"] == "replace"
    pos = m.joint_positions()
    np.testing.assert_allclose(pos[:, 1, 1], [1.0, 1.02])
    back, _ = read_bvh_text(tmp_path, format_bvh(m))
    np.testing.assert_allclose(back.joint_positions(), pos, atol=1e-9)


def read_bvh_text(tmp_path, text):
    p = tmp_path / "again.bvh"
    p.write_text(text)
    return read_bvh(p, units="m", up="+y")


def test_root_offset_added_when_channels_are_relative(tmp_path):
    p = tmp_path / "a.bvh"
    p.write_text(_small(root_offset="0 100 0", rows=("1 2 3 0 0 0 0 0 0",)))
    m, info = read_bvh(p, units="cm", up="+y")
    assert info.translation_modes["Hips"] == "add"
    np.testing.assert_allclose(m.root_translation[0], [0.01, 1.02, 0.03])


@pytest.mark.parametrize(
    "text, match, line",
    [
        (_small(rows=("0 90 0 0 0 0 0 0",)), "frame 0 has 8 values; the hierarchy has 9 channels", 19),
        (_small(chest_channels="3 Zrotation Xrotation Wrotation"), "unknown channel 'Wrotation'", 9),
        (_small().replace("Frames: 1", "Frames: 3"), "truncated: the header promises 3 frames but only 1 follow", 19),
        (_small().split("MOTION")[0], "no MOTION section", None),
        (_small(rows=("0 90 0 0 0 x 0 0 0",)), "frame 0: a value is not a number", 19),
        (_small().replace("OFFSET 0 10 0", "OFFSET 0 ten 0"), "expected a number for OFFSET y of joint Chest", 8),
        ("", "empty file", 1),
    ],
)
def test_bad_bvh(tmp_path, text, match, line):
    p = tmp_path / "bad.bvh"
    p.write_text(text)
    with pytest.raises(InputError, match=match) as exc:
        read_bvh(p)
    assert exc.value.source == str(p)
    if line is not None:
        assert exc.value.line == line
    assert str(p) in str(exc.value)


def test_unknown_rig_lists_markers_and_joints():
    with pytest.raises(InputError, match=r"could not map markers pelvis, .*joints seen: Root, Spine"):
        detect_profile(["Root", "Spine", "Arm"])


def test_markers_map_adds_a_rig(tmp_path):
    names = ["root", "belly", "chest", "neckbase", "skull"] + [f"{s}{j}" for s in "LR" for j in (
        "clav", "upper", "lower", "wrist", "thigh", "shin", "foot")]
    mapping = {"pelvis": "root", "neck": "neckbase", "head": "skull"}
    for s, side in (("L", "l"), ("R", "r")):
        mapping.update({f"{side}_shoulder": f"{s}upper", f"{side}_elbow": f"{s}lower", f"{side}_wrist": f"{s}wrist",
                        f"{side}_hip": f"{s}thigh", f"{side}_knee": f"{s}shin", f"{side}_ankle": f"{s}foot"})
    prof = detect_profile(names, override=mapping)
    assert prof.joint_of("l_wrist") == names.index("Lwrist")
    assert "l_toe" in prof.missing
    with pytest.raises(InputError, match="markers-map names joints the rig does not have: l_toe -> 'Ltoe'"):
        detect_profile(names, override={**mapping, "l_toe": "Ltoe"})


@needs_mocap
def test_files_as_other_tools_write_them(tmp_path):
    """The same motion read alike when the file has a UTF-8 byte-order mark, blank lines between frames,
    joint names with spaces (3ds Max's Biped: ``JOINT Bip01 L Thigh``), or a CC rig's names without their
    ``CC_Base_`` prefix (its Pelvis joint carries only the legs: the pelvis marker goes to Hip, where the
    spine and the legs part, and says so)."""
    src = MOCAP / "cmu-cc" / "cmu_06_01_walk.bvh"
    text = src.read_text()
    ref = read_clip(src)
    lines = text.splitlines()
    motion = next(i for i, l in enumerate(lines) if l.strip() == "MOTION")
    blank = "\n".join(lines[:motion + 10] + ["", "   "] + lines[motion + 10:]) + "\n"
    spaced = text.replace("CC_Base_L_", "CC Base L ").replace("CC_Base_R_", "CC Base R ")
    variants = {"bom.bvh": "\ufeff" + text, "blank.bvh": blank, "spaces.bvh": spaced,
                "noprefix.bvh": text.replace("CC_Base_", "")}
    for name, body in variants.items():
        (tmp_path / name).write_text(body, encoding="utf-8")
        got = read_clip(tmp_path / name)
        np.testing.assert_allclose(got.markers(), ref.markers(), atol=1e-9, err_msg=name)
    got = read_clip(tmp_path / "noprefix.bvh")
    assert got.motion.skeleton.names[got.profile.joint_of("pelvis")] == "Hip"
    assert any("Pelvis carries the legs but not the spine" in d for d in got.profile.doubts)
    assert "CC Base L Thigh" in read_clip(tmp_path / "spaces.bvh").motion.skeleton.names
