"""The ``celproxy annotate`` server without a browser (Starlette's TestClient)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner
from starlette.testclient import TestClient  # needs httpx2 (the test extra)

from celproxy.annotate import create_app
from celproxy.annotate.cli import annotate
from celproxy.annotate.document import interpolate_gaps, parse_markers
from celproxy.annotate.paths import OutsideRoot, resolve_inside
from celproxy.errors import InputError

BASE = "http://127.0.0.1:8765"
JSON = {"Content-Type": "application/json"}


@pytest.fixture
def sample(tmp_path, sample_dir) -> Path:
    work = tmp_path / "served"
    shutil.copytree(sample_dir, work)
    (tmp_path / "secret.txt").write_text("outside the served folder")
    return work


def client_for(work: Path, prior: bool = True, **kw) -> TestClient:
    app = create_app(work, work / "drawing.json", work / "prior_walk_06_01.bvh" if prior else None, **kw)
    return TestClient(app, base_url=BASE)


@pytest.fixture
def client(sample) -> TestClient:
    with client_for(sample) as c:
        yield c


def put_frames(client, frames: dict, headers=None, **kw):
    return client.put("/api/frames", content=json.dumps({"frames": frames}), headers=headers or JSON, **kw)


# ------------------------------------------------------------------------------------- files, safety

def test_files_inside_are_served(client, sample):
    r = client.get("/files/frames/0001.png")
    assert r.status_code == 200 and r.content == (sample / "frames" / "0001.png").read_bytes()
    assert client.get("/files/frames/9999.png").status_code == 404


@pytest.mark.parametrize("raw", [
    "/files/%2e%2e/secret.txt",          # encoded ..
    "/files/..%2fsecret.txt",            # encoded slash
    "/files/frames/%2e%2e/%2e%2e/secret.txt",
    "/files/%2Fetc%2Fpasswd",            # encoded absolute path
    "/files/%252e%252e/secret.txt",      # double-encoded
    "/files/frames%5c..%5c..%5csecret.txt",  # backslashes
    "/files/%00secret.txt",
])
def test_traversal_refused(client, raw):
    r = client.get(raw)
    assert r.status_code == 403, (raw, r.status_code, r.text)
    assert b"outside the served folder" not in r.content


def test_resolve_inside(tmp_path):
    root = tmp_path / "root"
    (root / "a").mkdir(parents=True)
    (root / "a" / "f.png").write_bytes(b"x")
    assert resolve_inside(root, "a/f.png") == (root / "a" / "f.png").resolve()
    (tmp_path / "secret.txt").write_text("s")
    (root / "link").symlink_to(tmp_path)  # a link out of the folder
    for bad in ("../x", "a/../../x", "/etc/passwd", "", "C:/x", "link/secret.txt", "%2e%2e/x", "a\\..\\..\\x"):
        with pytest.raises(OutsideRoot):
            resolve_inside(root, bad)


def test_loopback_host_only(client):
    assert client.get("/api/session", headers={"Host": "evil.example:8765"}).status_code == 400
    assert client.get("/api/session", headers={"Host": "localhost:8765"}).status_code == 200


def test_writes_need_json_and_own_origin(client, sample):
    before = (sample / "drawing.json").read_bytes()
    body = json.dumps({"frames": {"0": {"points": {}}}})
    assert client.put("/api/frames", content=body, headers={"Content-Type": "text/plain"}).status_code == 415
    r = client.put("/api/frames", content=body, headers={**JSON, "Origin": "http://evil.example"})
    assert r.status_code == 403
    assert (sample / "drawing.json").read_bytes() == before


def test_large_bodies_refused(sample):
    before = (sample / "drawing.json").read_bytes()
    with client_for(sample, max_body=4096) as c:
        big = json.dumps({"frames": {"0": {"points": {"pelvis": [1.0, 2.0]}, "pad": "x" * 5000}}})
        r = c.put("/api/frames", content=big, headers=JSON)
        assert r.status_code == 413
        # streamed (chunked, no Content-Length): counted while reading
        def chunks():
            for _ in range(10):
                yield b" " * 1000
        r = c.put("/api/frames", content=chunks(), headers=JSON)
        assert r.status_code == 413
        small = json.dumps({"frames": {"0": {"points": {"pelvis": [1.0, 2.0]}}}})
        assert c.put("/api/frames", content=small, headers=JSON).status_code == 200
    assert (sample / "drawing.json").read_bytes() != before


# -------------------------------------------------------------------------------------- editing

def test_edit_saved_atomically(client, sample):
    doc = client.get("/api/drawing").json()
    fr = {"points": dict(doc["frames"][3]["points"]), "boxes": {"l_shin": [[1, 2], [3, 4], [5, 6], [7, 8.123456]]}}
    fr["points"]["head"] = [10.12345, 20.5]
    fr["points"]["l_toe"] = None          # marked not visible
    del fr["points"]["r_toe"]             # not annotated
    r = put_frames(client, {"3": fr})
    assert r.status_code == 200
    saved = json.loads((sample / "drawing.json").read_text())
    f3 = saved["frames"][3]
    assert f3["points"]["head"] == [10.123, 20.5]
    assert f3["points"]["l_toe"] is None and "r_toe" not in f3["points"]
    assert f3["boxes"]["l_shin"][3] == [7, 8.123]
    assert f3["image"] == doc["frames"][3]["image"]
    assert saved["frames"][4] == doc["frames"][4]
    assert not [p for p in sample.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("frame, field", [
    ({"points": {"head": "here"}}, "points.head"),
    ({"points": {"wing": [1, 2]}}, "points.wing"),
    ({"points": {"head": [1e6, 2]}}, "points.head"),
    ({"points": {}, "boxes": {"tail": [[0, 0]] * 4}}, "boxes.tail"),
    ({"points": {}, "image": "../secret.txt"}, "image"),
])
def test_bad_edit_refused_file_unchanged(client, sample, frame, field):
    before = (sample / "drawing.json").read_bytes()
    r = put_frames(client, {"5": frame})
    assert r.status_code == 422
    err = r.json()
    assert err["frame"] == 5 and err["field"] == field and err["source"].endswith("drawing.json")
    assert "drawing.json: frame 5: field" in err["error"]
    assert (sample / "drawing.json").read_bytes() == before
    assert client.get("/api/drawing").json() == json.loads(before)


def test_bad_json_and_bad_frame(client, sample):
    before = (sample / "drawing.json").read_bytes()
    r = client.put("/api/frames", content=b'{"frames": {"0": {"points": {"head": [NaN, 1]}}}}', headers=JSON)
    assert r.status_code == 400
    assert client.put("/api/frames", content=b"{not json", headers=JSON).status_code == 400
    r = put_frames(client, {"480": {"points": {}}})
    assert r.status_code == 422 and "no frame 480" in r.json()["error"]
    assert (sample / "drawing.json").read_bytes() == before


def test_new_drawing_from_a_folder(tmp_path):
    from PIL import Image

    folder = tmp_path / "shots"
    folder.mkdir()
    for i in range(3):
        Image.new("RGB", (64, 48), "white").save(folder / f"f{i:02d}.png")
    app = create_app(folder, folder / "drawing.json", fps=12, markers=parse_markers("pelvis,head,neck"))
    with TestClient(app, base_url=BASE) as c:
        assert not (folder / "drawing.json").exists()
        doc = c.get("/api/drawing").json()
        assert doc["image_size"] == [64, 48] and doc["fps"] == 12 and doc["markers"] == ["pelvis", "neck", "head"]
        assert [f["image"] for f in doc["frames"]] == ["f00.png", "f01.png", "f02.png"]
        assert c.get("/api/session").json()["drawing_exists"] is False
        assert put_frames(c, {"1": {"points": {"head": [5, 6]}}}).status_code == 200
    saved = json.loads((folder / "drawing.json").read_text())
    assert saved["frames"][1]["points"] == {"head": [5.0, 6.0]} and saved["frames"][0]["points"] == {}
    from celproxy.io.drawing_json import read_drawing

    assert read_drawing(folder / "drawing.json").n_frames == 3


def test_folder_without_images(tmp_path):
    with pytest.raises(InputError, match="no frame images"):
        create_app(tmp_path, tmp_path / "drawing.json")
    with pytest.raises(InputError, match="unknown marker"):
        parse_markers("pelvis,tail")


def test_interpolate_gaps():
    frames = [{"points": {"a": [0.0, 0.0], "b": [0.0, 0.0], "c": [1.0, 1.0]}},
              {"points": {"b": None}},
              {"points": {"a": [5.0, 1.0]}},
              {"points": {}},
              {"points": {"a": [8.0, 10.0], "b": [4.0, 4.0], "c": [3.0, 3.0]}}]
    changed = interpolate_gaps(frames, ["a", "b", "c"], 0, 4)
    assert changed == [1, 2, 3]
    assert frames[1]["points"]["a"] == [2.5, 0.5]           # between frame 0 and the keyed frame 2
    assert frames[3]["points"]["a"] == [6.5, 5.5]
    assert frames[1]["points"]["b"] is None                  # not visible: kept, and bounds no run
    assert "b" not in frames[2]["points"] and "b" not in frames[3]["points"]
    assert frames[2]["points"]["c"] == [2.0, 2.0]            # set on both ends: a straight line by frame
    # a range that does not reach a second key changes nothing
    frames2 = [{"points": {"a": [0.0, 0.0]}}, {"points": {}}, {"points": {"a": [2.0, 2.0]}}]
    assert interpolate_gaps(frames2, ["a"], 0, 1) == []


def test_interpolate_endpoint(client, sample):
    doc = client.get("/api/drawing").json()
    frames = {str(i): {"points": {}} for i in range(11, 15)}
    assert put_frames(client, frames).status_code == 200
    r = client.post("/api/interpolate", content=json.dumps({"start": 10, "end": 15}), headers=JSON)
    assert r.status_code == 200 and sorted(r.json()["frames"], key=int) == ["11", "12", "13", "14"]
    saved = json.loads((sample / "drawing.json").read_text())
    a, b = doc["frames"][10]["points"]["l_wrist"], doc["frames"][15]["points"]["l_wrist"]
    want = [round(a[k] + 2 / 5 * (b[k] - a[k]), 3) for k in range(2)]
    assert saved["frames"][12]["points"]["l_wrist"] == pytest.approx(want, abs=1e-3)
    r = client.post("/api/interpolate", content=json.dumps({"start": 15, "end": 10}), headers=JSON)
    assert r.status_code == 422


# ---------------------------------------------------------------------------------- view, prior, scan

def test_view_sidecar(client, sample):
    side = sample / "drawing.view.json"
    assert client.get("/api/view").json() == {"view": None}
    r = client.put("/api/view", content=json.dumps({"azimuth": 80.5, "elevation": 10}), headers=JSON)
    assert r.status_code == 200
    assert json.loads(side.read_text()) == {"format": "celproxy.view", "version": 1, "azimuth": 80.5,
                                            "elevation": 10.0, "source": "manual"}
    r = client.put("/api/view", content=json.dumps({"azimuth": 80, "elevation": 120}), headers=JSON)
    assert r.status_code == 422 and r.json()["field"] == "elevation"
    assert json.loads(side.read_text())["elevation"] == 10.0
    assert client.request("DELETE", "/api/view", headers=JSON).status_code == 200 and not side.exists()


def test_prior_payload(client, sample):
    p = client.get("/api/prior").json()
    assert p["available"] and p["name"] == "prior_walk_06_01.bvh"
    assert len(p["points"][0]) == len(p["markers"]) == 21 and len(p["points"]) == len(p["file_frames"])
    assert p["parents"][p["markers"].index("head")] == p["markers"].index("neck")
    with client_for(sample, prior=False) as c:
        p = c.get("/api/prior").json()
        assert p["available"] is False and "--prior" in p["message"]
        r = c.post("/api/solve", headers=JSON)
        assert r.status_code == 422 and "--prior" in r.json()["error"]


def test_scan_frame(client):
    r = client.post("/api/scan/0", headers=JSON)
    assert r.status_code == 200
    res = r.json()
    assert res["boxes"], res["warnings"]
    from celproxy.core.drawing import LIMB_NAMES

    for limb, quad in res["boxes"].items():
        assert limb in LIMB_NAMES and len(quad) == 4 and all(len(c) == 2 for c in quad)
    assert client.post("/api/scan/99", headers=JSON).status_code == 422


# ------------------------------------------------------------------------------------------ solve

def test_solve_and_review(client, sample):
    assert client.get("/api/review").json()["solved"] is False
    r = client.post("/api/solve", headers=JSON)
    assert r.status_code == 202 and r.json()["state"] == "running"
    assert client.app.state.solve.wait(120)
    s = client.get("/api/solve").json()
    assert s["state"] == "done", s["error"]
    out = sample / "celproxy-out"
    assert {"proxy.json", "proxy.glb", "report.json"} <= {p.name for p in out.iterdir()}
    rv = client.get("/api/review").json()
    assert rv["solved"] and rv["frames"] == 48 and len(rv["markers"]) == 21
    errs = [e for fr in rv["error_px"] for e in fr if e is not None]
    assert len(errs) == 48 * 21 and max(errs) < 1e-2  # level 1 is exact in the image
    assert rv["per_marker"]["head"]["drawn_frames"] == 48
    outline = rv["volumes"][0]["outline"][0]
    assert len(outline) == 4 and all(c is not None and len(c) == 2 for c in outline)
    assert client.get("/files/celproxy-out/proxy.glb").content[:4] == b"glTF"


def test_solve_uses_a_manual_view(client, sample):
    client.put("/api/view", content=json.dumps({"azimuth": 90, "elevation": 0}), headers=JSON)
    client.post("/api/solve", headers=JSON)
    assert client.app.state.solve.wait(120)
    assert client.get("/api/solve").json()["state"] == "done"
    view = json.loads((sample / "celproxy-out" / "proxy.json").read_text())["view"]
    assert view["searched"] is False and view["relative_azimuth"] == pytest.approx(90.0)


# -------------------------------------------------------------------------------------------- CLI

def test_cli_bad_target(tmp_path):
    res = CliRunner().invoke(annotate, [str(tmp_path / "nope.json"), "--no-browser"])
    assert res.exit_code == 2 and "nope.json: file does not exist" in res.output
    res = CliRunner().invoke(annotate, [str(tmp_path), "--no-browser", "--markers", "pelvis,wing"])
    assert res.exit_code == 2 and "unknown marker(s) wing" in res.output


def test_index_and_static(client):
    r = client.get("/")
    assert r.status_code == 200 and "importmap" in r.text
    for path in ("/static/js/main.js", "/static/vendor/three/build/three.module.min.js",
                 "/static/vendor/three/build/three.core.min.js",
                 "/static/vendor/three/examples/jsm/loaders/GLTFLoader.js"):
        assert client.get(path).status_code == 200, path
    assert client.get("/static/../app.py").status_code == 404


def test_automatic_view(client, sample):
    r = client.post("/api/view/auto", headers=JSON)
    assert r.status_code == 200, r.text
    v = r.json()
    assert abs(v["azimuth"] - 90.0) < 15.0 and v["searched"] is True  # the sample is drawn from the side
    assert len(v["prior_frames"]) == 48 and v["prior_frames"] == sorted(v["prior_frames"])
    assert not (sample / "drawing.view.json").exists()  # the page stores it with PUT /api/view


# ----------------------------------------------------------- lost updates (issue 15, item 5)

def test_a_file_changed_on_disk_is_not_overwritten(client, sample):
    path = sample / "drawing.json"
    assert put_frames(client, {"0": {"points": {"pelvis": [100.0, 100.0]}}}).status_code == 200
    doc = json.loads(path.read_text())
    doc["frames"][1]["points"]["pelvis"] = [5.0, 5.0]  # another program's edit
    path.write_text(json.dumps(doc))
    theirs = path.read_bytes()
    r = put_frames(client, {"0": {"points": {"pelvis": [120.0, 100.0]}}})
    assert r.status_code == 409 and r.json()["conflict"] is True
    assert "another program changed the file" in r.json()["error"] and path.read_bytes() == theirs
    # reload: the page gets the other program's drawing, and saves go on from it
    r = client.post("/api/drawing/reload", content="{}", headers=JSON)
    assert r.status_code == 200 and r.json()["frames"][1]["points"]["pelvis"] == [5.0, 5.0]
    assert put_frames(client, {"0": {"points": {"pelvis": [130.0, 100.0]}}}).status_code == 200
    saved = json.loads(path.read_text())
    assert saved["frames"][0]["points"]["pelvis"] == [130.0, 100.0] and saved["frames"][1]["points"]["pelvis"] == [5.0, 5.0]


def test_a_touched_file_with_the_same_bytes_is_no_conflict(client, sample):
    path = sample / "drawing.json"
    data = path.read_bytes()
    path.write_bytes(data)  # new mtime, same content
    os.utime(path, ns=(1, 1))
    assert put_frames(client, {"0": {"points": {"pelvis": [100.0, 100.0]}}}).status_code == 200


@pytest.mark.parametrize("damage", ["corrupt", "delete"])
def test_a_corrupted_or_deleted_file_is_not_silently_rewritten(client, sample, damage):
    path = sample / "drawing.json"
    if damage == "corrupt":
        path.write_text('{"format": "celproxy.drawing", "version": 1, "frames": [')
    else:
        path.unlink()
    r = put_frames(client, {"0": {"points": {"pelvis": [100.0, 100.0]}}})
    assert r.status_code == 409 and r.json()["conflict"] is True
    assert ("no longer a valid drawing" if damage == "corrupt" else "was deleted") in r.json()["reason"]
    assert (not path.exists()) if damage == "delete" else path.read_text().endswith("[")
    r = client.post("/api/drawing/reload", content="{}", headers=JSON)
    assert r.status_code == 422  # nothing valid to reload
    r = client.put("/api/frames", headers=JSON,
                   content=json.dumps({"frames": {"0": {"points": {"pelvis": [100.0, 100.0]}}}, "overwrite": True}))
    assert r.status_code == 200 and json.loads(path.read_text())["frames"][0]["points"]["pelvis"] == [100.0, 100.0]


# ------------------------------------------------------- origins, hosts, bad numbers (issue 15, item 12)

@pytest.mark.parametrize("origin", ["http://localhost:3000", "https://127.0.0.1:8765", "https://127.0.0.1",
                                    "http://127.0.0.1:8765.evil.com", "null", "http://127.0.0.1"])
def test_only_the_servers_own_origin_may_write(client, sample, origin):
    before = (sample / "drawing.json").read_bytes()
    r = put_frames(client, {"0": {"points": {"pelvis": [1.0, 2.0]}}}, headers={**JSON, "Origin": origin})
    assert r.status_code == 403 and (sample / "drawing.json").read_bytes() == before


def test_the_servers_own_origins_may_write(client):
    for origin in ("http://127.0.0.1:8765", "http://localhost:8765"):
        r = put_frames(client, {"0": {"points": {"pelvis": [1.0, 2.0]}}}, headers={**JSON, "Origin": origin})
        assert r.status_code == 200, origin


@pytest.mark.parametrize("host", ["127.0.0.1:8765@evil.com", "127.0.0.1:9999", "127.0.0.1:8765:1", "127.0.0.1.evil.com",
                                  "user@127.0.0.1:8765", " 127.0.0.1:8765", ""])
def test_hosts_are_parsed_strictly(client, host):
    assert client.get("/api/session", headers={"Host": host}).status_code == 400


@pytest.mark.parametrize("name", ["Host", "Origin", "Content-Type"])
def test_duplicate_headers_are_refused(client, sample, name):
    value = {"Host": "127.0.0.1:8765", "Origin": "http://127.0.0.1:8765", "Content-Type": "application/json"}[name]
    headers = [("content-type", "application/json")] if name != "Content-Type" else []
    headers += [(name.lower(), value), (name.lower(), value)]
    before = (sample / "drawing.json").read_bytes()
    r = client.put("/api/frames", content=json.dumps({"frames": {}}), headers=headers)
    assert r.status_code == 400 and (sample / "drawing.json").read_bytes() == before


@pytest.mark.parametrize("body", [
    '{"frames": {"0": {"points": {"pelvis": [1' + "0" * 5000 + ', 2]}}}}',
    '{"frames": {"0": {"points": {"pelvis": [1e999, 2]}}}}',
    '{"frames": {"0": {"points": {"pelvis": [NaN, 2]}}}}',
    "[" * 50_000,
    '{"frames": ' + '{"a": ' * 200 + "1" + "}" * 201,
])
def test_hostile_bodies_get_400(client, sample, body):
    before = (sample / "drawing.json").read_bytes()
    with client_for(sample, max_body=1 << 20) as c:
        r = c.put("/api/frames", content=body, headers=JSON)
    assert r.status_code == 400, r.text
    assert (sample / "drawing.json").read_bytes() == before


def test_files_dot_is_400_and_a_busy_solve_says_why(client):
    assert client.get("/files/.").status_code == 400
    assert client.get("/files/./").status_code == 400
    job = client.app.state.solve
    import threading
    gate = threading.Event()
    assert job.start(lambda: gate.wait(10) and [])
    try:
        r = client.post("/api/solve", content="{}", headers=JSON)
        assert r.status_code == 409 and "a solve is running" in r.json()["error"]
    finally:
        gate.set()


def test_a_running_solve_says_what_it_is_doing(client, sample):
    r = client.post("/api/solve", content="{}", headers=JSON)
    assert r.status_code == 202
    seen = set()
    import time
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        s = client.get("/api/solve").json()
        if s["state"] != "running":
            break
        if s["step"]:
            seen.add(s["step"].split(":")[0].split(" ")[0])
            assert s["elapsed"] >= 0
        time.sleep(0.05)
    assert s["state"] == "done", s
    assert seen & {"fitting", "solving", "writing"}, seen


def test_images_outside_the_folder_are_served_when_the_drawing_lists_them(outside_drawing, sample_dir):
    """A drawing imported with -o outside its images' folder, opened with --allow-outside-images: the page
    gets exactly the listed files (issue 17, item 2); other paths outside stay refused, and a listed link
    is refused with its reason."""
    from celproxy.io.drawing_json import allow_outside_images

    drawing, frames = outside_drawing
    work = drawing.parent
    with allow_outside_images():
        c = TestClient(create_app(work, work / "drawing.json"), base_url=BASE)
    session = c.get("/api/session").json()
    doc = c.get("/api/drawing").json()
    first, second = doc["frames"][0]["image"], doc["frames"][1]["image"]
    assert session["outside"][first] is None and session["outside"][second] == "it is a link"
    r = c.get("/outside", params={"path": first})
    assert r.status_code == 200 and r.content == (frames / Path(first).name).read_bytes()
    assert c.get("/outside", params={"path": second}).status_code == 404
    assert c.get("/outside", params={"path": "../../etc/passwd"}).status_code == 403
    assert c.get("/outside", params={"path": str(sample_dir / "drawing.json")}).status_code == 403


# ------------------------------------------------------------------------------ suggestions (issue 17)

def _keep_every(work: Path, step: int) -> dict:
    doc = json.loads((work / "drawing.json").read_text())
    for i, fr in enumerate(doc["frames"]):
        if i % step and i != len(doc["frames"]) - 1:
            fr["points"] = {}
    (work / "drawing.json").write_text(json.dumps(doc))
    return doc


def test_propagate_then_accept_a_frame_and_by_confidence(sample):
    """POST /api/propagate fills every missing marker as suggested (saved, version 2); accepting frame 1
    confirms its markers; accepting by confidence takes only the sure ones; edits keep suggestions."""
    _keep_every(sample, 4)
    with client_for(sample) as c:
        r = c.post("/api/propagate", content=json.dumps({"keyframes": None}), headers=JSON)
        assert r.status_code == 200, r.text
        doc = r.json()
        assert doc["version"] == 2 and len(doc["frames"][1]["suggested"]) == 21 and not doc["frames"][1]["points"]
        on_disk = json.loads((sample / "drawing.json").read_text())
        assert on_disk["frames"][2]["suggested"] == doc["frames"][2]["suggested"]
        r = c.post("/api/accept", content=json.dumps({"frames": [1]}), headers=JSON)
        assert r.status_code == 200 and list(r.json()["frames"]) == ["1"]
        fr1 = json.loads((sample / "drawing.json").read_text())["frames"][1]
        assert len(fr1["points"]) == 21 and "suggested" not in fr1
        # an edit of frame 2's points keeps its other suggestions
        assert put_frames(c, {"2": {"points": {"pelvis": [100.0, 200.0]}}}).status_code == 200
        fr2 = json.loads((sample / "drawing.json").read_text())["frames"][2]
        assert fr2["points"] == {"pelvis": [100.0, 200.0]} and len(fr2["suggested"]) == 21
        assert put_frames(c, {"5": {"points": {"pelvis": None}}}).status_code == 200  # marked not visible
        conf = [s["confidence"] for f in json.loads((sample / "drawing.json").read_text())["frames"]
                for s in (f.get("suggested") or {}).values()]
        cut = sorted(conf)[len(conf) // 2]
        r = c.post("/api/accept", content=json.dumps({"min_confidence": cut}), headers=JSON)
        after = json.loads((sample / "drawing.json").read_text())["frames"]
        left = [s["confidence"] for f in after for s in (f.get("suggested") or {}).values()]
        assert left and max(left) < cut and len(left) < len(conf)
        assert after[2]["points"]["pelvis"] == [100.0, 200.0]  # a confirmed point is never replaced
        c.post("/api/accept", content=json.dumps({"frames": [5]}), headers=JSON)
        f5 = json.loads((sample / "drawing.json").read_text())["frames"][5]
        assert f5["points"]["pelvis"] is None and len(f5["points"]) == 21  # nor a marker marked not visible
        bad = c.post("/api/accept", content=json.dumps({"min_confidence": 3}), headers=JSON)
        assert bad.status_code == 422 and bad.json()["field"] == "min_confidence"


def test_propagate_refuses_a_drawing_with_one_keyframe(sample):
    doc = json.loads((sample / "drawing.json").read_text())
    for fr in doc["frames"][1:]:
        fr["points"] = {}
    (sample / "drawing.json").write_text(json.dumps(doc))
    before = (sample / "drawing.json").read_bytes()
    with client_for(sample) as c:
        r = c.post("/api/propagate", content=json.dumps({}), headers=JSON)
    assert r.status_code == 422 and "at least two keyframes" in r.json()["error"]
    assert (sample / "drawing.json").read_bytes() == before
