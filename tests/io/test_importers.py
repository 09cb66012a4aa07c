"""Importers of other tools' keypoints: COCO, OpenPose, CharacterGAN, AnimatedDrawings."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import DATA, FIXTURES, needs_data
from PIL import Image

from celproxy.errors import InputError
from celproxy.io.drawing_json import allow_outside_images, read_drawing, write_drawing
from celproxy.io.importers import IMPORTERS, ImportResult
from celproxy.io.importers.animated_drawings import import_animated_drawings
from celproxy.io.importers.charactergan import import_charactergan
from celproxy.io.importers.coco import import_coco
from celproxy.io.importers.openpose import LAYOUTS, import_openpose, track_person

WATERCOLOR = DATA / "drawn" / "charactergan" / "Watercolor-Man"
CHARACTERS = DATA / "drawn" / "animated-drawings" / "characters"

# A standing person facing the camera (their right on the image's left), relative to the pelvis,
# pixels, y down; named as OpenPose and COCO name the points.
BODY = {
    "Nose": (0, -150), "Neck": (0, -120), "UpperNeck": (0, -130), "HeadTop": (0, -175),
    "REye": (-5, -156), "LEye": (5, -156), "REar": (-10, -152), "LEar": (10, -152),
    "RShoulder": (-25, -118), "RElbow": (-35, -85), "RWrist": (-40, -55),
    "LShoulder": (25, -118), "LElbow": (35, -85), "LWrist": (40, -55),
    "MidHip": (0, -40), "RHip": (-12, -40), "RKnee": (-14, 10), "RAnkle": (-15, 60),
    "LHip": (12, -40), "LKnee": (14, 10), "LAnkle": (15, 60),
    "LBigToe": (20, 70), "LSmallToe": (26, 68), "LHeel": (14, 66),
    "RBigToe": (-20, 70), "RSmallToe": (-26, 68), "RHeel": (-14, 66),
}
COCO17 = ["nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
          "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee",
          "right_knee", "left_ankle", "right_ankle"]


def coco_point(name: str) -> tuple[int, int]:
    """BODY's point for a COCO-17 name: ``left_wrist`` → ``LWrist``."""
    side, _, part = name.partition("_")
    return BODY[side[0].upper() + part.capitalize()] if part else BODY[name.capitalize()]


# ------------------------------------------------------------------------------------------ shared


def test_importers_registry():
    assert set(IMPORTERS) == {"coco", "openpose", "charactergan", "animated-drawings", "cvat-video", "label-studio"}
    assert IMPORTERS["openpose"] is import_openpose


# ------------------------------------------------------------------------------------ CharacterGAN


@needs_data
def test_watercolor_man_frames_markers_and_points():
    res = import_charactergan(WATERCOLOR, order="file")
    assert isinstance(res, ImportResult)
    seq = res.sequence
    assert seq.n_frames == 15
    assert len(seq.markers) == 14
    assert "pelvis" not in seq.markers and "neck" not in seq.markers  # not invented
    assert res.unmapped == ()
    assert seq.image_size == (250, 250)
    assert seq.fps == 12.0
    # Rows of keypoints.csv: "Head,74,47,0001.jpg", "Torso,69,99,0001.jpg", "Left-Hand,104,82,0001.jpg",
    # "Right-Foot,88,212,0001.jpg", "Head,107,43,0010.jpg".
    assert tuple(seq.points[0, seq.column("head")]) == (74, 47)
    assert tuple(seq.points[0, seq.column("spine")]) == (69, 99)
    assert tuple(seq.points[0, seq.column("l_wrist")]) == (104, 82)
    assert tuple(seq.points[0, seq.column("r_ankle")]) == (88, 212)
    assert Path(seq.images[2]).name == "0010.jpg"
    assert tuple(seq.points[2, seq.column("head")]) == (107, 43)
    assert all(Path(p).is_absolute() and Path(p).is_file() for p in seq.images)
    assert seq.visible.all()


@needs_data
def test_watercolor_man_matches_csv_and_round_trips(tmp_path):
    seq = import_charactergan(WATERCOLOR / "keypoints.csv", order="file").sequence
    with open(WATERCOLOR / "keypoints.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == 15 * 14
    order = [Path(p).name for p in seq.images]
    marker = {"Head": "head", "Torso": "spine", "Left-Hand": "l_wrist", "Right-Foot": "r_ankle", "Left-Knee": "l_knee"}
    for name, x, y, image in rows:
        if name in marker:
            assert tuple(seq.points[order.index(image), seq.column(marker[name])]) == (float(x), float(y))
    out = tmp_path / "watercolor.drawing.json"
    write_drawing(seq, out)
    with allow_outside_images():  # the images stay in the (read-only) shared folder
        back = read_drawing(out)
    assert back.markers == seq.markers
    assert back.image_size == (250, 250)
    np.testing.assert_array_equal(back.points, seq.points)
    assert [Path(p).resolve() for p in back.images] == [Path(p).resolve() for p in seq.images]


@needs_data
def test_charactergan_dino_natural_sort_and_tails_unmapped():
    res = import_charactergan(DATA / "drawn" / "charactergan" / "Dino", order="file")
    names = [Path(p).name for p in res.sequence.images]
    assert names[:3] == ["Walk (1).jpeg", "Walk (2).jpeg", "Walk (3).jpeg"]
    assert names[-1] == "Walk (10).jpeg"
    assert set(res.unmapped) == {"Tail-1", "Tail-2"}
    assert "l_shoulder" not in res.sequence.markers  # the Dino's far arm is not annotated


def _write_csv(folder: Path, lines: list[str]) -> Path:
    path = folder / "keypoints.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("bad, line", [("Torso,69,99", 2), ("Torso,sixty,99,a.jpg", 2), ("Torso,69,99,a.jpg,x", 2)])
def test_charactergan_malformed_row_names_line(tmp_path, bad, line):
    path = _write_csv(tmp_path, ["Head,74,47,a.jpg", bad, "Left-Hand,104,82,a.jpg"])
    with pytest.raises(InputError) as err:
        import_charactergan(path, image_size=(250, 250))
    assert f"keypoints.csv:{line}" in str(err.value)
    assert err.value.line == line


def test_charactergan_images_of_different_sizes(tmp_path):
    Image.new("RGB", (250, 250), "white").save(tmp_path / "a.png")
    Image.new("RGB", (200, 250), "white").save(tmp_path / "b.png")
    _write_csv(tmp_path, ["Head,74,47,a.png", "Head,70,40,b.png"])
    with pytest.raises(InputError) as err:
        import_charactergan(tmp_path)
    assert err.value.frame == 1 and "keypoints.csv" in str(err.value)


def test_charactergan_needs_image_size_without_images(tmp_path):
    _write_csv(tmp_path, ["Head,74,47,a.png", "Left-Foot,60,200,a.png", "Tail,10,10,a.png"])
    with pytest.raises(InputError, match="image_size"):
        import_charactergan(tmp_path)
    res = import_charactergan(tmp_path, image_size=(250, 250), fps=8)
    assert res.sequence.markers == ("head", "l_ankle")
    assert res.unmapped == ("Tail",)
    assert res.sequence.fps == 8
    assert any("not found" in n for n in res.notes)


# -------------------------------------------------------------------------------- AnimatedDrawings

AD_MAP = {"hip": "pelvis", "torso": "chest", "neck": "neck",
          "left_shoulder": "l_shoulder", "left_elbow": "l_elbow", "left_hand": "l_wrist",
          "right_shoulder": "r_shoulder", "right_elbow": "r_elbow", "right_hand": "r_wrist",
          "left_hip": "l_hip", "left_knee": "l_knee", "left_foot": "l_ankle",
          "right_hip": "r_hip", "right_knee": "r_knee", "right_foot": "r_ankle"}


@needs_data
@pytest.mark.parametrize("char", ["char1", "char2", "char3", "char4"])
def test_animated_drawings_humanoids(char):
    folder = CHARACTERS / char
    cfg = yaml.safe_load((folder / "char_cfg.yaml").read_text())
    res = import_animated_drawings(folder)
    seq = res.sequence
    assert seq.n_frames == 1
    assert {"pelvis", "chest", "l_wrist", "r_ankle"} <= set(seq.markers)
    assert set(seq.markers) == set(AD_MAP.values())
    assert "head" not in seq.markers
    for joint in cfg["skeleton"]:
        if joint["name"] in AD_MAP:
            assert tuple(seq.points[0, seq.column(AD_MAP[joint["name"]])]) == tuple(joint["loc"])
    assert seq.image_size == (cfg["width"], cfg["height"])
    assert Path(seq.segmentations[0]) == (folder / "mask.png").resolve()
    assert Path(seq.images[0]) == (folder / "texture.png").resolve()
    assert res.unmapped == ()
    assert any("root" in n for n in res.notes)


@needs_data
@pytest.mark.parametrize("char, limb", [("char5", "right_hand1 (on torso)"), ("char6", "right_foot_b (on root)")])
def test_animated_drawings_other_body_plans_refused(char, limb):
    """Six arms (char5) or four legs and no arms (char6): limbs no marker names, and no humanoid's
    wrists or ankles; refused, naming the limbs' ends."""
    with pytest.raises(InputError) as err:
        import_animated_drawings(CHARACTERS / char / "char_cfg.yaml")
    assert err.value.field == "skeleton" and limb in str(err.value)


def test_animated_drawings_extra_limbs_beside_a_humanoid_left_out(tmp_path):
    """A humanoid with one extra arm: the four limbs are imported, the extra one is said to be left out."""
    joints = [("root", 50, 60, None), ("hip", 50, 60, "root"), ("torso", 50, 30, "hip"), ("neck", 50, 20, "torso")]
    for side, dx in (("left", 1), ("right", -1)):
        joints += [(f"{side}_shoulder", 50 + 8 * dx, 30, "torso"), (f"{side}_elbow", 50 + 14 * dx, 40, f"{side}_shoulder"),
                   (f"{side}_hand", 50 + 18 * dx, 50, f"{side}_elbow"), (f"{side}_hip", 50 + 5 * dx, 60, "hip"),
                   (f"{side}_knee", 50 + 6 * dx, 75, f"{side}_hip"), (f"{side}_foot", 50 + 6 * dx, 90, f"{side}_knee")]
    joints += [("tail_base", 50, 62, "hip"), ("tail_tip", 60, 70, "tail_base")]
    doc = {"width": 100, "height": 100,
           "skeleton": [{"name": n, "loc": [x, y], "parent": p} for n, x, y, p in joints]}
    (tmp_path / "char_cfg.yaml").write_text(yaml.safe_dump(doc))
    res = import_animated_drawings(tmp_path)
    assert {"l_wrist", "r_wrist", "l_ankle", "r_ankle"} <= set(res.sequence.markers)
    assert any("1 more limbs left out (they end at tail_tip)" in n for n in res.notes)


def test_animated_drawings_malformed_yaml(tmp_path):
    path = tmp_path / "char_cfg.yaml"
    path.write_text("width: 100\nheight: 100\nskeleton:\n- name: hip\n  loc: [1, 2\n  parent: null\n")
    with pytest.raises(InputError) as err:
        import_animated_drawings(path)
    assert "char_cfg.yaml" in str(err.value) and err.value.line is not None


def test_animated_drawings_without_images_uses_yaml_size(tmp_path):
    doc = {"width": 120, "height": 90,
           "skeleton": [{"name": "root", "loc": [60, 50], "parent": None},
                        {"name": "hip", "loc": [60, 50], "parent": "root"},
                        {"name": "left_hand", "loc": [90, 40], "parent": "hip"}]}
    (tmp_path / "char_cfg.yaml").write_text(yaml.safe_dump(doc))
    seq = import_animated_drawings(tmp_path).sequence
    assert seq.image_size == (120, 90)
    assert seq.markers == ("pelvis", "l_wrist")
    assert seq.images == (None,) and seq.segmentations == (None,)


# -------------------------------------------------------------------------------------------- COCO


def coco_person(dx: float = 0, dy: float = 0, *, hidden=(), occluded=(), centre=(200, 240)) -> dict:
    kp = []
    for name in COCO17:
        x, y = coco_point(name)
        v = 0 if name in hidden else 1 if name in occluded else 2
        kp += [0, 0, 0] if v == 0 else [centre[0] + x + dx, centre[1] + y + dy, v]
    xs, ys = kp[0::3], kp[1::3]
    return {"keypoints": kp, "num_keypoints": sum(v > 0 for v in kp[2::3]),
            "bbox": [min(xs), min(ys), max(xs) - min(xs), max(ys) - min(ys)], "category_id": 1}


def write_coco(path: Path, images: list[tuple[int, str]], annotations: list[tuple[int, dict]], names=COCO17) -> Path:
    doc = {
        "images": [{"id": i, "file_name": f, "width": 640, "height": 480} for i, f in images],
        "annotations": [{"id": n, "image_id": i, **a} for n, (i, a) in enumerate(annotations)],
        "categories": [{"id": 1, "name": "person", "keypoints": list(names), "skeleton": []}],
    }
    path.write_text(json.dumps(doc))
    return path


def test_coco17_frames_visibility_and_followed_person(tmp_path):
    a0 = coco_person()
    a1 = coco_person(dx=6, dy=2)
    b1 = coco_person(centre=(450, 250))  # another person, listed first and with the larger box
    b1["bbox"][2] *= 1.5
    a2 = coco_person(dx=12, hidden=("left_wrist",), occluded=("right_knee",))
    path = write_coco(tmp_path / "person_keypoints.json",
                      [(7, "image10.png"), (8, "image2.png"), (9, "image1.png")],
                      [(9, a0), (8, b1), (8, a1), (7, a2)])
    res = import_coco(path)
    seq = res.sequence
    assert [Path(p).name for p in seq.images] == ["image1.png", "image2.png", "image10.png"]
    assert all(Path(p).is_absolute() and Path(p).parent == tmp_path for p in seq.images)
    assert seq.image_size == (640, 480)
    assert seq.fps == 24.0
    assert seq.markers == ("head", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
                           "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle")
    assert set(res.unmapped) == {"left_eye", "right_eye", "left_ear", "right_ear"}
    head = seq.points[:, seq.column("head")]
    np.testing.assert_array_equal(head, [[200, 90], [206, 92], [212, 90]])  # person A all along
    assert np.isnan(seq.points[2, seq.column("l_wrist")]).all()  # v = 0
    assert tuple(seq.points[2, seq.column("r_knee")]) == (200 - 14 + 12, 250)  # v = 1 kept
    assert seq.visible[:2].all()
    dropped = import_coco(path, occluded="drop").sequence
    assert np.isnan(dropped.points[2, dropped.column("r_knee")]).all()
    assert any("several people" in n for n in res.notes)


@pytest.mark.parametrize("hide_a, widen_b, expected_x", [((), 1.0, 200), (("nose",), 1.0, 450), ((), 2.0, 450)])
def test_coco_first_frame_choice(tmp_path, hide_a, widen_b, expected_x):
    """First frame: the most labelled keypoints; on a tie, the larger box."""
    a = coco_person(hidden=hide_a)
    a["bbox"][2] *= 1.5
    b = coco_person(centre=(450, 240))
    b["bbox"][2] *= widen_b
    path = write_coco(tmp_path / "c.json", [(1, "f1.png")], [(1, a), (1, b)])
    seq = import_coco(path).sequence
    assert seq.points[0, seq.column("l_shoulder"), 0] == expected_x + 25


def test_coco_image_without_annotation_and_real_image_size(tmp_path):
    Image.new("RGB", (640, 480), "white").save(tmp_path / "f1.png")
    path = write_coco(tmp_path / "c.json", [(1, "f1.png"), (2, "f2.png")], [(1, coco_person())])
    res = import_coco(path)
    assert res.sequence.n_frames == 2
    assert not res.sequence.visible[1].any()
    assert any("frame 1" in n for n in res.notes)
    Image.new("RGB", (320, 240), "white").save(tmp_path / "f1.png")
    with pytest.raises(InputError, match="320x240") as err:
        import_coco(path)
    assert err.value.frame == 0


def test_coco_cvat_custom_names(tmp_path):
    names = ["Head", "Neck", "Left Shoulder", "Left Elbow", "Left Wrist", "LeftHand", "right-shoulder", "r_elbow",
             "RightWrist", "Left Hip", "left_knee", "L Ankle", "r_hip", "r_knee", "Right Ankle", "tail"]
    kp = []
    for k in range(len(names)):
        kp += [100 + k, 50 + 2 * k, 2]
    doc_path = write_coco(tmp_path / "cvat.json", [(1, "frame_000000.png")], [(1, {"keypoints": kp, "category_id": 1})],
                          names=names)
    res = import_coco(doc_path)
    seq = res.sequence
    assert seq.markers == ("neck", "head", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
                           "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle")
    assert tuple(seq.points[0, seq.column("l_wrist")]) == (104, 58)  # "Left Wrist", not "LeftHand"
    assert tuple(seq.points[0, seq.column("r_knee")]) == (113, 76)
    assert tuple(seq.points[0, seq.column("head")]) == (100, 50)
    assert set(res.unmapped) == {"LeftHand", "tail"}
    assert any("LeftHand" in n for n in res.notes)


def test_coco_missing_annotations(tmp_path):
    path = tmp_path / "broken_coco.json"
    path.write_text(json.dumps({"images": [], "categories": []}))
    with pytest.raises(InputError) as err:
        import_coco(path)
    assert "broken_coco.json" in str(err.value) and err.value.field == "annotations"


def test_coco_wrong_keypoint_count(tmp_path):
    ann = coco_person()
    ann["keypoints"] = ann["keypoints"][:-3]
    path = write_coco(tmp_path / "c.json", [(1, "f1.png")], [(1, ann)])
    with pytest.raises(InputError) as err:
        import_coco(path)
    assert "c.json" in str(err.value) and err.value.frame == 0 and "keypoints" in err.value.field


# ---------------------------------------------------------------------------------------- OpenPose


def op_person(layout: str, centre=(200, 240), conf=0.9, *, drop=(), only=None, low=None, offset=0.0) -> list[float]:
    """One person's ``pose_keypoints_2d``: ``drop`` names are (0, 0, 0); ``low`` = {name: confidence}."""
    out = []
    for name in LAYOUTS[layout]:
        x, y = BODY[name]
        if name in drop or (only is not None and name not in only):
            out += [0.0, 0.0, 0.0]
        else:
            out += [centre[0] + x + offset, centre[1] + y, (low or {}).get(name, conf)]
    return out


def write_openpose(folder: Path, frames: list[list[list[float]]], prefix="clip") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for f, people in enumerate(frames):
        doc = {"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": p, "face_keypoints_2d": []}
                                          for p in people]}
        (folder / f"{prefix}_{f:012d}_keypoints.json").write_text(json.dumps(doc))
    return folder


@pytest.mark.parametrize("layout, title", [("body25", "BODY_25"), ("body25b", "BODY_25B"), ("coco18", "COCO-18")])
def test_openpose_layout_detected(tmp_path, layout, title):
    folder = write_openpose(tmp_path / "op", [[op_person(layout, centre=(200 + 5 * f, 240))] for f in range(3)])
    res = import_openpose(folder, image_size=(640, 480))
    assert f"layout detected: {title} " in res.notes[0]
    seq = res.sequence
    assert seq.n_frames == 3
    assert tuple(seq.points[1, seq.column("head")]) == (205, 90)  # the nose
    assert tuple(seq.points[1, seq.column("l_wrist")]) == (245, 185)
    assert tuple(seq.points[1, seq.column("r_shoulder")]) == (180, 122)
    assert "LEye" in res.unmapped and "REar" in res.unmapped
    if layout == "body25":
        assert tuple(seq.points[0, seq.column("pelvis")]) == (200, 200)
        assert tuple(seq.points[0, seq.column("neck")]) == (200, 120)
        assert tuple(seq.points[0, seq.column("l_toe")]) == (220, 310)
        assert {"LHeel", "LSmallToe", "RHeel", "RSmallToe"} <= set(res.unmapped)
    elif layout == "body25b":
        assert "pelvis" not in seq.markers  # no mid-hip point in BODY_25B; none is invented
        assert tuple(seq.points[0, seq.column("neck")]) == (200, 110)  # UpperNeck
        assert "HeadTop" in res.unmapped
    else:
        assert "pelvis" not in seq.markers and "l_toe" not in seq.markers
    assert seq.images == (None, None, None)


def test_openpose_explicit_layout_and_wrong_count(tmp_path):
    folder = write_openpose(tmp_path / "op", [[op_person("body25")]])
    res = import_openpose(folder, image_size=(640, 480), layout="body25")
    assert not any("layout detected" in n for n in res.notes)
    with pytest.raises(InputError) as err:
        import_openpose(folder, image_size=(640, 480), layout="coco18")
    assert "pose_keypoints_2d" in str(err.value)
    bad = write_openpose(tmp_path / "bad", [[op_person("body25")], [op_person("body25")[:60]]])
    with pytest.raises(InputError) as err:
        import_openpose(bad, image_size=(640, 480))
    assert "clip_000000000001_keypoints.json" in str(err.value)
    assert err.value.field == "pose_keypoints_2d" and err.value.frame == 1


def test_openpose_missing_and_low_confidence(tmp_path):
    person = op_person("body25", drop=("LWrist",), low={"LElbow": 0.05, "RElbow": 0.3})
    folder = write_openpose(tmp_path / "op", [[person]])
    seq = import_openpose(folder, image_size=(640, 480)).sequence
    assert np.isnan(seq.points[0, seq.column("l_wrist")]).all()  # (0, 0, 0)
    assert np.isnan(seq.points[0, seq.column("l_elbow")]).all()  # 0.05 < default 0.1
    assert seq.visible[0, seq.column("r_elbow")]
    loose = import_openpose(folder, image_size=(640, 480), min_confidence=0.01).sequence
    assert tuple(loose.points[0, loose.column("l_elbow")]) == (235, 155)
    assert np.isnan(loose.points[0, loose.column("l_wrist")]).all()  # still missing
    strict = import_openpose(folder, image_size=(640, 480), min_confidence=0.5).sequence
    assert np.isnan(strict.points[0, strict.column("r_elbow")]).all()
    with pytest.raises(InputError, match="min_confidence"):
        import_openpose(folder, image_size=(640, 480), min_confidence=2)


def test_openpose_follows_one_person_when_order_swaps(tmp_path):
    frames = []
    for f in range(4):
        a = op_person("body25", centre=(150 + 10 * f, 240), conf=0.9 if f == 0 else 0.5)
        b = op_person("body25", centre=(450 - 10 * f, 240), conf=0.6 if f == 0 else 0.95)
        frames.append([b, a] if f % 2 == 0 else [a, b])
    res = import_openpose(write_openpose(tmp_path / "op", frames), image_size=(640, 480))
    pelvis = res.sequence.points[:, res.sequence.column("pelvis")]
    np.testing.assert_array_equal(pelvis[:, 0], [150, 160, 170, 180])
    assert any("several people" in n for n in res.notes)


def test_openpose_split_person_is_merged(tmp_path):
    upper = [n for n in LAYOUTS["body25"] if BODY[n][1] <= -40]  # head to hips, MidHip included
    legs = [n for n in LAYOUTS["body25"] if BODY[n][1] >= -40 and n != "LHip" and n != "RHip"] + ["MidHip"]
    assert len(set(upper) & set(legs)) == 1
    frames = [
        [op_person("body25"), op_person("body25", centre=(500, 240))],
        [op_person("body25", centre=(500, 240)), op_person("body25", only=legs, offset=2),
         op_person("body25", only=upper)],
        [op_person("body25")],
    ]
    folder = write_openpose(tmp_path / "op", frames)
    res = import_openpose(folder, image_size=(640, 480))
    seq = res.sequence
    assert seq.visible[1].all()
    assert tuple(seq.points[1, seq.column("l_ankle")]) == (217, 300)  # from the legs detection
    assert tuple(seq.points[1, seq.column("head")]) == (200, 90)  # from the upper-body detection
    assert any(n.startswith("frame 1: merged 2 detections") for n in res.notes)
    unmerged = import_openpose(folder, image_size=(640, 480), merge_distance=0.0).sequence
    assert np.isnan(unmerged.points[1, unmerged.column("l_ankle")]).all()
    assert tuple(unmerged.points[1, unmerged.column("head")]) == (200, 90)


def test_openpose_overlapping_neighbour_is_not_merged():
    """A second detection that shares many keypoints with the followed one is someone else."""
    K = 3
    prev = np.array([[[0, 0, 1], [10, 0, 1], [0, 20, 1]]], float)
    near = np.array([[1, 0, 1], [11, 0, 1], [np.nan, np.nan, 0]], float)
    other = np.array([[2, 1, 1], [12, 1, 1], [2, 21, 1]], float)
    track = track_person([prev, np.stack([near, other])], merge_distance=0.5)
    assert track.chosen.tolist() == [0, 0]
    assert track.merged == ((), ())
    assert np.isnan(track.poses[1, 2, 0]) and track.poses[1, 2, 2] == 0
    assert track.poses.shape == (2, K, 3)


def test_track_person_gaps_and_centroid_distance():
    a = np.array([[[0, 0, 0.9], [np.nan, np.nan, 0]]])
    nobody = np.empty((0, 2, 3))
    # Frame 3: no keypoint in common with frame 1's pose; the centroids decide, not the confidence.
    far = np.array([[np.nan, np.nan, 0], [300, 300, 0.99]])
    close = np.array([[np.nan, np.nan, 0], [12, 12, 0.5]])
    track = track_person([nobody, a, nobody, np.stack([far, close])])
    assert track.chosen.tolist() == [-1, 0, -1, 1]
    assert np.isnan(track.poses[[0, 2]][..., 0]).all()
    np.testing.assert_array_equal(track.poses[3, 1], [12, 12, 0.5])


def test_openpose_nobody_frame_single_file_and_images(tmp_path):
    folder = write_openpose(tmp_path / "op", [[op_person("coco18")], [], [op_person("coco18")]])
    with pytest.raises(InputError, match="image_size"):
        import_openpose(folder)
    res = import_openpose(folder, image_size=(640, 480))
    assert not res.sequence.visible[1].any() and res.sequence.visible[[0, 2]].any(axis=1).all()
    assert any("frame 1: nobody" in n for n in res.notes)
    one = import_openpose(folder / "clip_000000000002_keypoints.json", image_size=(640, 480))
    assert one.sequence.n_frames == 1
    images = tmp_path / "frames"
    images.mkdir()
    for f in range(3):
        Image.new("RGB", (640, 480), "white").save(images / f"clip_{f:012d}.png")
    seq = import_openpose(folder, images_dir=images).sequence
    assert seq.image_size == (640, 480)
    assert seq.images[2] == str(images / "clip_000000000002.png")
    (images / "clip_000000000002.png").unlink()
    with pytest.raises(InputError) as err:
        import_openpose(folder, images_dir=images)
    assert err.value.frame == 2 and err.value.field == "images_dir"


@needs_data
def test_charactergan_in_the_artists_order():
    """animation_list.txt gives the frames and their order; keypoint frames it leaves out are named."""
    listed = [ln.strip() for ln in (WATERCOLOR / "animation_list.txt").read_text().splitlines() if ln.strip()]
    res = import_charactergan(WATERCOLOR)
    assert [Path(p).name for p in res.sequence.images] == listed
    assert any("left out" in n and "0001.jpg" in n and "0090.jpg" in n for n in res.notes), res.notes
    by_file = import_charactergan(WATERCOLOR, order="file").sequence
    names = [Path(p).name for p in by_file.images]
    for i, img in enumerate(listed):
        np.testing.assert_array_equal(res.sequence.points[i], by_file.points[names.index(img)])


def test_charactergan_listed_frames_without_keypoints_are_kept_empty(tmp_path):
    (tmp_path / "keypoints.csv").write_text("Head,10,20,b.png\nTorso,11,30,b.png\nHead,12,20,a.png\nTorso,13,30,a.png\n")
    (tmp_path / "animation_list.txt").write_text("b.png\nc.png\na.png\n")
    res = import_charactergan(tmp_path, image_size=(64, 64))
    seq = res.sequence
    assert [Path(p).name for p in seq.images] == ["b.png", "c.png", "a.png"]
    assert seq.points[0, seq.column("head")].tolist() == [10.0, 20.0] and np.isnan(seq.points[1]).all()
    assert any("without keypoints" in n and "c.png" in n for n in res.notes)
    with pytest.raises(InputError, match="no animation_list.txt"):
        (tmp_path / "animation_list.txt").unlink()
        import_charactergan(tmp_path, image_size=(64, 64), order="list")


def test_openpose_folder_with_any_file_names(tmp_path):
    """Pose2Sim-style names (cam01.0000.json ...), in frame order by the number in the name, an empty
    frame kept, a JSON file that is no OpenPose frame skipped, and the assumed fps said."""
    folder = tmp_path / "op"
    folder.mkdir()
    for f in (0, 1, 2, 10):
        people = [] if f == 2 else [{"pose_keypoints_2d": op_person("body25", centre=(200 + 5 * f, 240))}]
        (folder / f"cam01.{f:04d}.json").write_text(json.dumps({"version": 1.3, "people": people}))
    (folder / "config.json").write_text(json.dumps({"project": "not a frame"}))
    res = import_openpose(folder, image_size=(640, 480))
    seq = res.sequence
    assert seq.n_frames == 4 and np.isnan(seq.points[2]).all() and not np.isnan(seq.points[3]).all()
    assert seq.points[3, seq.column("pelvis"), 0] > seq.points[1, seq.column("pelvis"), 0]  # 0010 after 0001
    assert any("config.json" in n for n in res.notes) and any("assumed 24" in n for n in res.notes), res.notes
    images = tmp_path / "img"
    images.mkdir()
    from PIL import Image

    for f in (0, 1, 2, 10):
        Image.new("RGB", (320, 200)).save(images / f"cam01.{f:04d}.png")
    seq = import_openpose(folder, images_dir=images).sequence
    assert seq.image_size == (320, 200) and Path(seq.images[3]).name == "cam01.0010.png"


def test_openpose_folder_without_frames(tmp_path):
    (tmp_path / "a.json").write_text("{}")
    with pytest.raises(InputError, match="no OpenPose JSON files"):
        import_openpose(tmp_path, image_size=(640, 480))


# ----------------------------------------------------------------------------------- CVAT for video

CVAT_FIXTURE = FIXTURES / "cvat_video_skeleton.xml"


def test_cvat_video_skeleton_track(tmp_path):
    from celproxy.io.importers import import_cvat_video

    res = import_cvat_video(CVAT_FIXTURE)
    seq = res.sequence
    assert seq.n_frames == 5 and seq.image_size == (640, 480)  # meta/task/size is 5: frame 4 has nothing
    w = seq.column("l_wrist")
    assert seq.points[0, w].tolist() == [360.0, 240.0]
    assert seq.points[1, w].tolist() == [362.0, 240.0]  # occluded: kept as visible by default
    assert np.isnan(seq.points[2, w]).all()  # outside the frame
    assert seq.points[3, seq.column("head")].tolist() == [326.0, 100.0]  # nose → head; interpolated frames read
    assert np.isnan(seq.points[4]).all() and "ghost" in res.unmapped
    assert any("1 point(s) outside" in n and "1 occluded" in n for n in res.notes), res.notes
    dropped = import_cvat_video(CVAT_FIXTURE, occluded="drop")
    assert np.isnan(dropped.sequence.points[1, dropped.sequence.column("l_wrist")]).all()


def test_cvat_video_points_tracks_and_bad_input(tmp_path):
    from celproxy.io.importers import import_cvat_video

    xml = ['<?xml version="1.0"?><annotations><version>1.1</version><meta><task><size>3</size>'
           '<mode>interpolation</mode><original_size><width>200</width><height>100</height></original_size>'
           '</task></meta>']
    for k, (name, x) in enumerate((("left_hip", 50), ("right_hip", 60), ("left_knee", 52), ("right_knee", 62))):
        xml.append(f'<track id="{k}" label="{name}">' + "".join(
            f'<points frame="{f}" outside="0" occluded="0" keyframe="1" points="{x + f},{40 + k}"/>' for f in range(3))
            + "</track>")
    xml.append("</annotations>")
    (tmp_path / "annotations.xml").write_text("".join(xml))
    seq = import_cvat_video(tmp_path).sequence  # the folder
    assert seq.n_frames == 3 and seq.points[2, seq.column("r_knee")].tolist() == [64.0, 43.0]
    (tmp_path / "annotations.xml").write_text('<?xml version="1.0"?><!DOCTYPE a [<!ENTITY x "y">]><annotations>&x;</annotations>')
    with pytest.raises(InputError, match="entities are not allowed"):
        import_cvat_video(tmp_path)
    (tmp_path / "annotations.xml").write_text("<annotations><track")
    with pytest.raises(InputError, match="malformed XML"):
        import_cvat_video(tmp_path)
    from click.testing import CliRunner

    from celproxy.cli import main

    r = CliRunner().invoke(main, ["import", "cvat-video", str(CVAT_FIXTURE), "-o", str(tmp_path / "d.json")])
    assert r.exit_code == 0 and "5 frames" in r.output, r.output


def _cvat_points_xml(meta: str, frames, extra: str = "") -> str:
    """A CVAT for video 1.1 file of four points tracks at the CVAT frame numbers ``frames``."""
    xml = ['<?xml version="1.0"?><annotations><version>1.1</version><meta><task>' + meta
           + '<original_size><width>200</width><height>100</height></original_size></task></meta>']
    for k, (name, x) in enumerate((("left_hip", 50), ("right_hip", 60), ("left_knee", 52), ("right_knee", 62))):
        xml.append(f'<track id="{k}" label="{name}">' + "".join(
            f'<points frame="{f}" outside="0" occluded="0" keyframe="1" points="{x + i},{40 + k}"/>'
            for i, f in enumerate(frames)) + (extra if k == 0 else "") + "</track>")
    return "".join(xml) + "</annotations>"


def test_cvat_video_frames_numbered_from_the_tasks_start_frame_and_step(tmp_path):
    """CVAT numbers a task's frames from its start_frame in steps of frame_filter's step=N (its video
    exports of a task cut from frame 100, or of every 2nd frame): the drawing's frames are the task's,
    in order, and the images are found by CVAT's frame number. A number that is not one of the task's
    frames is refused; a track's end marked past the last frame (outside) is not a frame."""
    from celproxy.io.importers import import_cvat_video

    meta = "<size>3</size><mode>annotation</mode><start_frame>100</start_frame><stop_frame>104</stop_frame>"
    (tmp_path / "annotations.xml").write_text(_cvat_points_xml(
        meta + "<frame_filter>step=2</frame_filter>", (100, 102, 104),
        '<points frame="106" outside="1" occluded="0" keyframe="1" points="0,0"/>'))
    (tmp_path / "images").mkdir()
    for n in (100, 102, 104):
        Image.new("RGB", (200, 100), "white").save(tmp_path / "images" / f"frame_{n:06d}.png")
    seq = import_cvat_video(tmp_path).sequence  # mode "annotation" (a task made from images), tracks inside
    assert seq.n_frames == 3
    assert seq.points[:, seq.column("l_hip")].tolist() == [[50.0, 40.0], [51.0, 40.0], [52.0, 40.0]]
    assert [Path(p).name for p in seq.images] == ["frame_000100.png", "frame_000102.png", "frame_000104.png"]
    for frames, why in (((100, 101, 102), "frame 101 is not one of the task's frames"),
                        ((100, 102, 200000), "frame 200000 is not one of the task's frames")):
        (tmp_path / "annotations.xml").write_text(_cvat_points_xml(meta + "<frame_filter>step=2</frame_filter>", frames))
        with pytest.raises(InputError, match=why):
            import_cvat_video(tmp_path)


def test_cvat_video_never_keeps_one_point_silently_over_another(tmp_path):
    """Two points for one label in one frame (two characters drawn as points tracks, a repeated
    element) and a points shape with several points are refused, naming the frame and the label."""
    from celproxy.io.importers import import_cvat_video

    meta = "<size>2</size><mode>interpolation</mode>"
    twice = _cvat_points_xml(meta, (0, 1)).replace(
        "</annotations>", '<track id="9" label="left_hip"><points frame="1" outside="0" occluded="0" '
                          'keyframe="1" points="90,40"/></track></annotations>')
    (tmp_path / "annotations.xml").write_text(twice)
    with pytest.raises(InputError, match="two points labelled 'left_hip'") as err:
        import_cvat_video(tmp_path)
    assert err.value.frame == 1
    (tmp_path / "annotations.xml").write_text(_cvat_points_xml(meta, (0, 1)).replace('points="50,40"', 'points="50,40;90,40"'))
    with pytest.raises(InputError, match="expected one point x,y; found 2"):
        import_cvat_video(tmp_path)


def test_coco_ids_as_text_and_an_empty_task(tmp_path):
    """Exporters write ids as numbers or as text ("1"); a task with no annotation yet (or none visible)
    is refused in one line, not with a traceback."""
    ann = coco_person()
    path = write_coco(tmp_path / "k.json", [(1, "a.png")], [(1, {**ann, "category_id": "1"})])
    doc = json.loads(path.read_text())
    doc["annotations"][0]["image_id"] = "1"
    path.write_text(json.dumps(doc))
    assert np.isfinite(import_coco(path).sequence.points).any()
    for anns in ([], [(1, {**ann, "keypoints": [0 if k % 3 == 2 else v for k, v in enumerate(ann["keypoints"])]})]):
        with pytest.raises(InputError, match="no marker is labelled in any frame"):
            import_coco(write_coco(tmp_path / "e.json", [(1, "a.png")], anns))


def test_import_keeps_what_celproxy_did_not_write(tmp_path):
    """The drawing an import writes carries a checksum: a drawing written by hand (no checksum) or
    changed since celproxy wrote it (in an editor, in `celproxy annotate`) is not replaced without
    --force; celproxy's own output is. The output is never one of the frames' images, --force or not.
    The limits the drawing's reader holds it to are checked at import (a frame rate of 1e9)."""
    from click.testing import CliRunner

    from celproxy.cli import main

    Image.new("RGB", (640, 480), "white").save(tmp_path / "a.png")
    src = write_coco(tmp_path / "k.json", [(1, "a.png")], [(1, coco_person())])
    out = tmp_path / "drawing.json"

    def run(*args):
        return CliRunner().invoke(main, ["import", "coco", str(src), "-o", *args])

    assert run(str(out)).exit_code == 0
    assert run(str(out)).exit_code == 0  # its own output, unchanged: replaced
    doc = json.loads(out.read_text())
    doc["fps"] = 12
    out.write_text(json.dumps(doc))
    r = run(str(out))
    assert r.exit_code == 2 and "changed since celproxy wrote it" in r.output and json.loads(out.read_text())["fps"] == 12
    doc.pop("checksum")
    out.write_text(json.dumps(doc))
    r = run(str(out))
    assert r.exit_code == 2 and "has no checksum" in r.output
    assert run(str(out), "--force").exit_code == 0
    r = run(str(tmp_path / "a.png"), "--force")
    assert r.exit_code == 2 and "is, or holds, an input" in r.output
    with Image.open(tmp_path / "a.png") as im:
        assert im.size == (640, 480)
    r = run(str(tmp_path / "d2.json"), "--fps", "1e9")
    assert r.exit_code == 2 and "frame rate" in r.output and not (tmp_path / "d2.json").exists()


def test_exports_as_the_tools_lay_them_out(tmp_path):
    """Label Studio's upload names ("9f2c1a7e-0010.png") order frames by the user's part; CVAT's COCO zip
    keeps its images in images/<subset>/ beside annotations/; an --image-size that contradicts the
    frames' images is refused; a tool's "R_Hand" is the wrist, as "Right Hand" is (celproxy's own
    lower-case "r_hand" is the hand's end)."""
    ann = coco_person()
    ls = tmp_path / "ls"
    ls.mkdir()
    uploads = [(1, "ffff0000-0002.png"), (2, "0000ffff-0010.png"), (3, "a1b2c3d4-0001.png")]
    anns = [(i, coco_person(dx=i)) for i, _ in uploads]
    seq = import_coco(write_coco(ls / "k.json", uploads, anns)).sequence
    assert seq.points[:, seq.column("l_wrist"), 0].tolist() == [
        ann["keypoints"][3 * COCO17.index("left_wrist")] + dx for dx in (3, 1, 2)]
    cvat = tmp_path / "cvat"
    (cvat / "annotations").mkdir(parents=True)
    (cvat / "images" / "default").mkdir(parents=True)
    Image.new("RGB", (640, 480), "white").save(cvat / "images" / "default" / "walk_1.png")
    src = write_coco(cvat / "annotations" / "person_keypoints_default.json", [(1, "walk_1.png")], [(1, ann)])
    res = import_coco(src)
    assert Path(res.sequence.images[0]) == (cvat / "images" / "default" / "walk_1.png").absolute()
    assert not any("not found" in n for n in res.notes)
    with pytest.raises(InputError, match="image_size 500x500 was given but the frame's image"):
        import_coco(src, image_size=(500, 500))
    names = ["R_Hand", "r_elbow", "Left Hand", "l_hand"]
    kp = sum(([100 + 10 * k, 100, 2] for k in range(4)), [])
    seq = import_coco(write_coco(tmp_path / "n.json", [(1, "x.png")], [(1, {"keypoints": kp, "category_id": 1})],
                                 names=names)).sequence
    assert {"r_wrist", "r_elbow", "l_wrist", "l_hand"} <= set(seq.markers)


def test_openpose_folder_with_gaps_or_two_sequences(tmp_path):
    """Files missing from the numbering are said in a note (the drawing's frames are the files in order);
    a folder of two cameras' files (cam0_..., cam1_...) is two sequences, refused."""
    frames = [[op_person("body25", centre=(200 + 5 * f, 240))] for f in range(5)]
    folder = write_openpose(tmp_path / "op", frames)
    for f in (2, 3):
        (folder / f"clip_{f:012d}_keypoints.json").unlink()
    res = import_openpose(folder, image_size=(640, 480))
    assert res.sequence.n_frames == 3 and any("skip 2 frame(s)" in n for n in res.notes), res.notes
    write_openpose(tmp_path / "op", frames[:2], prefix="cam1")
    with pytest.raises(InputError, match="2 numbered sequences"):
        import_openpose(folder, image_size=(640, 480))


def test_label_studio_json_and_json_min(tmp_path):
    """Label Studio's exports of a keypoint project: x, y in percent of original_width/height; frames in
    the order of the user's file names (the upload prefix left out), images found beside the export under
    either name; a cancelled annotation skipped; JSON-MIN read the same; two points with one label in a
    task refused."""
    from celproxy.io.importers import IMPORTERS

    labels = {"Left Wrist": (25.0, 50.0), "right_knee": (60.0, 80.0), "Nose": (50.0, 10.0), "tail": (5.0, 5.0)}

    def result(label, x, y, w=400, h=200):
        return {"type": "keypointlabels", "from_name": "kp", "to_name": "img", "original_width": w,
                "original_height": h, "image_rotation": 0,
                "value": {"x": x, "y": y, "width": 0.5, "keypointlabels": [label]}}

    tasks = []
    for k, (prefix, frame) in enumerate((("0000ffff", 2), ("ffff0000", 10), ("a1b2c3d4", 1))):
        res = [result(lab, x + frame, y) for lab, (x, y) in labels.items()]
        anns = [{"result": res[:1], "was_cancelled": True}, {"result": res, "was_cancelled": False}]
        tasks.append({"id": k, "data": {"img": f"/data/upload/3/{prefix}-walk_{frame}.png"}, "annotations": anns})
        Image.new("RGB", (400, 200), "white").save(tmp_path / f"walk_{frame}.png")
    (tmp_path / "export.json").write_text(json.dumps(tasks))
    res = IMPORTERS["label-studio"](tmp_path / "export.json")
    seq = res.sequence
    assert seq.image_size == (400, 200) and seq.n_frames == 3
    assert [Path(p).name for p in seq.images] == ["walk_1.png", "walk_2.png", "walk_10.png"]
    assert seq.points[:, seq.column("l_wrist")].tolist() == [[104.0, 100.0], [108.0, 100.0], [140.0, 100.0]]
    assert seq.points[0, seq.column("r_knee")].tolist() == [244.0, 160.0]
    assert seq.points[0, seq.column("head")].tolist() == [204.0, 20.0]
    assert "tail" in res.unmapped
    minimal = [{"image": t["data"]["img"], "id": t["id"],
                "kp": [{**r["value"], "original_width": 400, "original_height": 200}
                       for r in t["annotations"][1]["result"]]} for t in tasks]
    (tmp_path / "min.json").write_text(json.dumps(minimal))
    assert np.array_equal(IMPORTERS["label-studio"](tmp_path / "min.json").sequence.points, seq.points)
    tasks[0]["annotations"][1]["result"].append(result("Nose", 1.0, 1.0))
    (tmp_path / "export.json").write_text(json.dumps(tasks))
    with pytest.raises(InputError, match="two points labelled 'Nose'"):
        IMPORTERS["label-studio"](tmp_path / "export.json")
