"""celproxy.drawing and celproxy.camera files: round trips, and every kind of bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from celproxy.core.camera import Camera, intrinsics, look_at
from celproxy.core.drawing import DrawnSequence
from celproxy.errors import InputError
from celproxy.io.camera_json import read_camera, write_camera
from celproxy.io.drawing_json import allow_outside_images, read_drawing, write_drawing


def good_drawing() -> dict:
    return {
        "format": "celproxy.drawing", "version": 1, "image_size": [200, 100], "fps": 24,
        "markers": ["pelvis", "l_wrist", "r_knee"],
        "frames": [
            {"image": "frames/0001.png", "points": {"pelvis": [100, 50], "l_wrist": [120.5, 40], "r_knee": None}},
            {"points": {"pelvis": [101, 50], "r_knee": [90, 80]},
             "boxes": {"l_forearm": [[1, 2], [3, 4], [5, 6], [7, 8]]}},
        ],
    }


def write(tmp_path, doc, name="d.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def test_drawing_round_trip(tmp_path):
    seq = read_drawing(write(tmp_path, good_drawing()))
    assert seq.n_frames == 2 and seq.markers == ("pelvis", "l_wrist", "r_knee")
    assert seq.visible.tolist() == [[True, True, False], [True, False, True]]
    assert seq.images[0] == str(tmp_path / "frames/0001.png") and seq.images[1] is None
    assert np.isnan(seq.boxes["l_forearm"][0]).all()
    np.testing.assert_allclose(seq.boxes["l_forearm"][1], [[1, 2], [3, 4], [5, 6], [7, 8]])
    out = tmp_path / "sub" / "again.json"
    write_drawing(seq, out)
    with pytest.raises(InputError, match="leaves the drawing's folder") as exc:
        read_drawing(out)  # images outside the drawing's folder need the user's say-so
    assert exc.value.frame == 0 and exc.value.field == "image"
    with allow_outside_images():
        back = read_drawing(out)
    np.testing.assert_allclose(back.points, seq.points)
    assert back.images[0] == str(tmp_path / "sub" / "../frames/0001.png")
    assert json.loads(out.read_text())["frames"][0]["image"] == "../frames/0001.png"


@pytest.mark.parametrize(
    "mutate, match, frame, field",
    [
        (lambda d: d.update(format="celproxy.camera"), 'expected "format": "celproxy.drawing"', None, "format"),
        (lambda d: d.update(version=3), "unsupported version 3", None, "version"),
        (lambda d: d["frames"][0].update(suggested={}), "suggested. needs version 2", 0, "suggested"),
        (lambda d: d.update(version=2) or d["frames"][0].update(suggested={"pelvis": {"at": [1, 2], "source": "guess"}}), "unknown source", 0, "suggested.pelvis.source"),
        (lambda d: d.update(version=2) or d["frames"][0].update(suggested={"pelvis": {"at": [1, 2], "source": "prior", "confidence": 2}}), "from 0 to 1", 0, "suggested.pelvis.confidence"),
        (lambda d: d.update(markers=["pelvis", "elbow"]), "unknown marker name 'elbow'", None, "markers"),
        (lambda d: d["frames"][1]["points"].update(l_elbow=[1, 2]), "marker 'l_elbow': not in the file's 'markers' list", 1, "points.l_elbow"),
        (lambda d: d["frames"][1]["points"].update(nose=[1, 2]), "marker 'nose': unknown marker", 1, "points.nose"),
        (lambda d: d["frames"][0]["points"].update(pelvis=[float("nan"), 3]), "expected a finite number, found nan", 0, "points.pelvis"),
        (lambda d: d["frames"][0]["points"].update(pelvis=[float("inf"), 3]), "expected a finite number, found inf", 0, "points.pelvis"),
        (lambda d: d["frames"][1]["points"].update(pelvis=[5000, 3]), r"point \(5000, 3\) lies far outside the 200x100 image", 1, "points.pelvis"),
        (lambda d: d["frames"][1]["points"].update(pelvis=[5, "3"]), "expected a number", 1, "points.pelvis"),
        (lambda d: d["frames"][1]["points"].update(pelvis=[5]), r"expected \[x, y\]", 1, "points.pelvis"),
        (lambda d: d.update(frames=[]), "the sequence is empty", None, "frames"),
        (lambda d: d.update(image_size=[200]), r"expected \[width, height\]", None, "image_size"),
        (lambda d: d.update(fps=0), "expected a positive number", None, "fps"),
        (lambda d: d["frames"][1]["boxes"].update(l_forearm=[[1, 2]]), "expected four corners", 1, "boxes.l_forearm"),
        (lambda d: d["frames"][0].update(pionts={}), "unknown field", 0, "pionts"),
    ],
)
def test_bad_drawing(tmp_path, mutate, match, frame, field):
    doc = good_drawing()
    mutate(doc)
    p = write(tmp_path, json.dumps(doc))  # Python's json writes NaN/Infinity tokens, as some tools do
    with pytest.raises(InputError, match=match) as exc:
        read_drawing(p)
    assert exc.value.source == str(p)
    assert exc.value.frame == frame
    assert exc.value.field == field
    msg = str(exc.value)
    assert msg.startswith(str(p)) and "\n" not in msg
    if frame is not None:
        assert f"frame {frame}" in msg


def test_malformed_json_names_the_line(tmp_path):
    p = write(tmp_path, '{\n  "format": "celproxy.drawing",\n  "version": 1,,\n}')
    with pytest.raises(InputError, match="malformed JSON") as exc:
        read_drawing(p)
    assert exc.value.line == 3
    assert f"{p}:3:" in str(exc.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="file does not exist"):
        read_drawing(tmp_path / "nope.json")


def make_camera(F=1):
    R, t = look_at(np.array([3.0, 1.5, 4.0]), np.array([0, 1.0, 0]))
    return Camera(np.broadcast_to(intrinsics(800, (640, 480)), (F, 3, 3)), np.broadcast_to(R, (F, 3, 3)),
                  np.broadcast_to(t, (F, 3)), (640, 480))


def test_camera_round_trip(tmp_path):
    cam = make_camera(3)
    p = tmp_path / "camera.json"
    write_camera(cam, p)
    back = read_camera(p, n_frames=3)
    for a, b in ((cam.K, back.K), (cam.R, back.R), (cam.t, back.t)):
        np.testing.assert_allclose(a, b, atol=1e-6)
    with pytest.raises(InputError, match=r"has 3 cameras; expected 1 \(static\) or one per drawn frame \(5\)"):
        read_camera(p, n_frames=5)


@pytest.mark.parametrize(
    "mutate, match, field",
    [
        (lambda d: d["frames"][0].update(R=[[1, 0, 0], [0, 2, 0], [0, 0, 1]]), "R is not a rotation", "R"),
        (lambda d: d["frames"][0].update(R=[[1, 0, 0], [0, 1, 0], [0, 0, -1]]), "R is not a rotation", "R"),
        # found by the fuzz test: a huge entry overflowed RᵀR (a RuntimeWarning, not a one-line error)
        (lambda d: d["frames"][0].update(R=[[1e308, 0, 0], [0, 1, 0], [0, 0, 1]]), "R is not a rotation", "R"),
        (lambda d: d["frames"][0].update(t=[0, 0, 1e9]), "expected at most", "t"),
        (lambda d: d["frames"][0].update(K=[[800, 0, 320], [0, 800, 240], [0, 1, 1]]), "expected K =", "K"),
        (lambda d: d["frames"][0].update(t=[0, 1]), "expected a list of 3 numbers", "t"),
        (lambda d: d["frames"][0].update(t=[0, 1, float("nan")]), "expected a finite number", "t"),
        (lambda d: d.update(version="1"), "unsupported version", "version"),
    ],
)
def test_bad_camera(tmp_path, mutate, match, field):
    p = tmp_path / "c.json"
    write_camera(make_camera(), p)
    doc = json.loads(p.read_text())
    mutate(doc)
    p.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=match) as exc:
        read_camera(p)
    assert exc.value.field == field


def test_atomic_write_keeps_old_file_on_failure(tmp_path, monkeypatch):
    p = tmp_path / "d.json"
    seq = DrawnSequence(("head",), np.array([[[1.0, 2.0]]]), (10, 10), 12)
    write_drawing(seq, p)
    before = p.read_text()
    import celproxy.io.atomic as atomic

    def boom(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", boom)  # fails after the temporary file is half-written
    with pytest.raises(OSError):
        write_drawing(seq, p)
    assert p.read_text() == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["d.json"]  # no temporary left behind


def test_suggestions_round_trip_and_count_as_drawn_unless_confirmed_only(tmp_path):
    """A drawing with suggested markers is written as version 2 (version 1 without), read back the same,
    and with_suggestions() takes them as drawn where nothing is confirmed."""
    from celproxy.core.drawing import SUGGESTION_SOURCES, DrawnSequence, Suggestions

    F, M = 4, 3
    pts = np.full((F, M, 2), np.nan)
    pts[0] = [[10, 20], [30, 40], [50, 60]]
    sp = np.full((F, M, 2), np.nan)
    sp[1] = [[11, 21], [31, 41], [51, 61]]
    sp[0, 0] = [99, 99]  # where a point is confirmed: dropped
    src = np.zeros((F, M), int)
    src[1] = [1, 2, 3]
    src[0, 0] = 2
    conf = np.where(src > 0, 0.5, 0.0)
    seq = DrawnSequence(("pelvis", "l_knee", "r_knee"), pts, (200, 100), 24.0, suggested=Suggestions(sp, src, conf))
    assert seq.suggested.present.sum() == 3 and not seq.suggested.present[0].any()
    out = tmp_path / "d.json"
    write_drawing(seq, out)
    doc = json.loads(out.read_text())
    assert doc["version"] == 2 and doc["frames"][1]["suggested"]["r_knee"] == {"at": [51.0, 61.0], "source": "tracked", "confidence": 0.5}
    back = read_drawing(out)
    np.testing.assert_array_equal(back.suggested.source, seq.suggested.source)
    np.testing.assert_allclose(back.suggested.points[1], sp[1])
    merged = back.with_suggestions()
    assert merged.suggested is None and merged.visible[:2].all() and not merged.visible[2:].any()
    assert not back.confirmed_only().visible[1].any()
    write_drawing(back.confirmed_only(), out)
    assert json.loads(out.read_text())["version"] == 1
    assert SUGGESTION_SOURCES[3] == "tracked"


def test_json_is_written_with_rows_on_one_line_and_reads_back_the_same():
    """dumps_json: a frame's points on one line, dicts indented, any nesting read back equal; NaN refused."""
    from celproxy.io.atomic import dumps_json

    doc = {"format": "x", "points": [[[1.5, 2.0, 3.0], None], [[1, 2, 3], [4, 5, 6]]], "radius": [[0.1, 0.2]] * 3,
           "empty": [], "none": {}, "nested": {"a": [{"b": [1, [2, [3]]]}], 3: True}, "tuple": (1, 2), "s": "é"}
    text = dumps_json(doc)
    assert json.loads(text) == json.loads(json.dumps(doc))
    lines = text.splitlines()
    assert '    [[1.5,2.0,3.0],null],' in lines and '  "radius": [[0.1,0.2],[0.1,0.2],[0.1,0.2]],' in lines
    assert text.endswith("}\n")
    with pytest.raises(ValueError):
        dumps_json({"a": [float("nan")]})
    # numpy arrays (written by orjson) read back as their lists, with the same lines
    rng = np.random.default_rng(0)
    arrays = {"points": rng.normal(size=(4, 3, 3)), "radius": rng.random((5, 2)), "filled": rng.random((2, 3)) > 0.5,
              "frames": np.arange(4), "f32": rng.random(3).astype(np.float32), "none": np.zeros((0, 3)),
              "strided": rng.normal(size=(6, 4))[::2, ::3]}
    text = dumps_json(arrays)
    as_lists = {k: v.tolist() for k, v in arrays.items()}
    back = json.loads(text)
    assert back.keys() == as_lists.keys()
    for k, a in arrays.items():  # float32: its shortest decimal, which reads back as the same float32
        np.testing.assert_array_equal(np.asarray(back[k], dtype=a.dtype).reshape(a.shape), a)
    assert [ln for ln in text.splitlines() if ln.startswith("    [[")] == [
        ln for ln in dumps_json({"points": as_lists["points"]}).splitlines() if ln.startswith("    [[")]
    for bad in (np.array([1.0, np.nan]), np.array([[np.inf]]), np.full((2, 2, 2), np.nan)):
        with pytest.raises(ValueError):
            dumps_json({"a": bad})
