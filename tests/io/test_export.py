"""The glTF (.glb) and USD (.usdc, .usda) exporters: read back, the Khronos validator, atomic writes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from conftest import TESTS, _validator_missing, need_blender, run_gltf_validator

if not os.environ.get("CI"):  # CI installs the exporters' dependencies: a missing one fails there
    pytest.importorskip("pygltflib")
    pytest.importorskip("pxr")
import pygltflib  # noqa: E402
from pxr import Gf, Usd, UsdGeom  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from celproxy.core.camera import Camera, intrinsics, look_at  # noqa: E402
from celproxy.io import meshes  # noqa: E402
from celproxy.io.gltf import write_proxy_glb  # noqa: E402
from celproxy.io.usd import write_proxy_usd  # noqa: E402
from celproxy.proxies.model import Proxy, Sphere, Volume  # noqa: E402

F = 5
FPS = 24.0
SIZE = (640, 480)
NAN_FRAME = 2  # l_wrist is not solved in this frame


def make_proxy() -> Proxy:
    """5 frames; pelvis, l_elbow, l_wrist (NaN in frame 2) and r_wrist (never solved); a tracking camera."""
    t = np.arange(F, dtype=float)
    pts = np.full((F, 4, 3), np.nan)
    pts[:, 0] = np.stack([0.1 * t, np.full(F, 1.0), np.zeros(F)], axis=-1)
    pts[:, 1] = pts[:, 0] + [0.3, 0.2, 0.05]
    pts[:, 2] = pts[:, 1] + np.stack([0.25 * np.cos(0.3 * t), -0.05 * t - 0.02, 0.25 * np.sin(0.3 * t)], axis=-1)
    pts[NAN_FRAME, 2] = np.nan
    Rs, ts = [], []
    for i in range(F):
        R, tt = look_at(np.array([0.5 + 0.2 * i, 1.5, 4.0]), np.array([0.1 * i, 1.0, 0.0]))
        Rs.append(R)
        ts.append(tt)
    K = intrinsics(800.0, SIZE, principal=(330.0, 230.0))
    cam = Camera(np.repeat(K[None], F, axis=0), np.array(Rs), np.array(ts), SIZE)
    radius = np.stack([0.05 + 0.005 * t, 0.03 + 0.002 * t], axis=-1)
    return Proxy(
        markers=("pelvis", "l_elbow", "l_wrist", "r_wrist"),
        fps=FPS,
        image_size=SIZE,
        camera=cam,
        points=pts,
        filled=np.zeros((F, 4), bool),
        prior_frames=np.arange(F),
        volumes=(
            Volume("l_forearm", "l_elbow", "l_wrist", radius),
            Volume("r_forearm", "l_elbow", "r_wrist", radius),  # needs the never-solved marker
        ),
        spheres=(Sphere("l_elbow", 0.05 + 0.001 * t),),
    )


def held(proxy: Proxy, marker: str) -> np.ndarray:
    p = proxy.point(marker).copy()
    if marker == "l_wrist":
        p[NAN_FRAME] = p[NAN_FRAME - 1]  # nearest solved frame; a tie goes to the earlier one
    return p


@pytest.fixture(scope="module")
def proxy() -> Proxy:
    return make_proxy()


# --------------------------------------------------------------------------------------- meshes


def _outward(P, T, outward_dir):
    v0, v1, v2 = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    n = np.cross(v1 - v0, v2 - v0)
    return np.einsum("ij,ij->i", n, outward_dir((v0 + v1 + v2) / 3))


def test_unit_meshes_wind_outward():
    m = meshes.unit_cylinder(16)

    def cyl_out(c):
        o = c.copy()
        o[:, 1] = 0
        o[c[:, 1] > 0.999] = [0, 1, 0]
        o[c[:, 1] < 0.001] = [0, -1, 0]
        return o

    assert (_outward(m.positions, m.triangles, cyl_out) > 0).all()
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1)
    top = m.positions[:, 1] == 1
    moved = np.linalg.norm(m.top_delta, axis=1) > 0
    assert moved.sum() == 32 and (moved <= top).all()
    P, N, T = meshes.unit_sphere()
    assert (_outward(P, T, lambda c: c) > 0).all()
    assert np.allclose(np.linalg.norm(P, axis=1), 1)


def test_hold_nearest_and_never():
    a = np.array([[np.nan], [1.0], [np.nan], [np.nan], [np.nan], [5.0], [np.nan]])
    out, ok = meshes.hold(a)
    assert ok and out[:, 0].tolist() == [1, 1, 1, 1, 5, 5, 5]
    _, ok = meshes.hold(np.full((3, 3), np.nan))
    assert not ok


def test_axis_rotations_degenerate():
    axis = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, -2, 0], [0, 1e-12, 0]], float)
    q = meshes.axis_rotations(axis)
    R = Rotation.from_quat(q).as_matrix()
    y = R[:, :, 1]
    assert np.allclose(y[0], [1, 0, 0]) and np.allclose(y[1], [1, 0, 0]) and np.allclose(y[2], [1, 0, 0])
    assert np.allclose(y[3], [0, -1, 0]) and np.allclose(y[4], y[3])
    assert np.isfinite(q).all() and np.allclose(np.linalg.norm(q, axis=1), 1)
    fr = meshes.axis_frames(np.zeros((1, 3)), np.array([[0, 1.0, 0]]), np.array([0.0]), np.array([0.1]))
    assert fr["scale"][0, 0] == meshes.EPS_RADIUS and np.isfinite(fr["weight"]).all()


# ----------------------------------------------------------------------------------------- glTF


class Glb:
    def __init__(self, path: Path):
        self.g = pygltflib.GLTF2.load_binary(str(path))
        self.blob = self.g.binary_blob()
        self.nodes = {n.name: i for i, n in enumerate(self.g.nodes)}

    def data(self, index: int) -> np.ndarray:
        acc = self.g.accessors[index]
        view = self.g.bufferViews[acc.bufferView]
        dtype = {pygltflib.FLOAT: np.float32, pygltflib.UNSIGNED_SHORT: np.uint16, pygltflib.UNSIGNED_INT: np.uint32}[acc.componentType]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc.type]
        start = view.byteOffset + (acc.byteOffset or 0)
        a = np.frombuffer(self.blob, dtype=dtype, count=acc.count * width, offset=start)
        return a.reshape(acc.count, width) if width > 1 else a

    def track(self, node: str, path: str) -> tuple[np.ndarray, np.ndarray]:
        (anim,) = self.g.animations
        for ch in anim.channels:
            if ch.target.node == self.nodes[node] and ch.target.path == path:
                s = anim.samplers[ch.sampler]
                assert s.interpolation == "LINEAR"
                return self.data(s.input), self.data(s.output)
        raise AssertionError(f"no {path} track on {node}")


def _target_position(target) -> int:
    """A morph target's POSITION accessor (pygltflib reads targets back as dicts)."""
    return target["POSITION"] if isinstance(target, dict) else target.POSITION


@pytest.fixture(scope="module")
def glb_path(proxy, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("glb") / "proxy.glb"
    write_proxy_glb(proxy, path)
    return path


@pytest.fixture(scope="module")
def glb(glb_path) -> Glb:
    return Glb(glb_path)


def test_glb_nodes_and_metadata(glb, proxy):
    assert set(glb.nodes) == {"marker_pelvis", "marker_l_elbow", "marker_l_wrist", "volume_l_forearm", "sphere_l_elbow", "camera"}
    g = glb.g
    assert len(g.scenes) == 1 and g.scene == 0 and sorted(g.scenes[0].nodes) == list(range(len(g.nodes)))
    ex = g.asset.extras
    assert ex["generator"] == "celproxy" and ex["fps"] == FPS and ex["markers"] == list(proxy.markers)
    assert set(ex["skipped"]) == {"marker_r_wrist", "volume_r_forearm"}
    for i, acc in enumerate(g.accessors):
        if acc.componentType == pygltflib.FLOAT:
            assert np.isfinite(glb.data(i)).all()


def test_glb_accessor_bounds(glb):
    g = glb.g
    prims = [p for m in g.meshes for p in m.primitives]
    checked = [p.attributes.POSITION for p in prims] + [_target_position(t) for p in prims for t in p.targets]
    checked += list({s.input for s in g.animations[0].samplers})
    assert len(checked) == 4  # cylinder, sphere, the morph target, one shared time input
    for i in checked:
        d = glb.data(i).reshape(g.accessors[i].count, -1)
        assert g.accessors[i].min == pytest.approx(d.min(axis=0).tolist())
        assert g.accessors[i].max == pytest.approx(d.max(axis=0).tolist())
    times = glb.data(g.animations[0].samplers[0].input)
    assert np.allclose(times, np.arange(F) / FPS)


def test_glb_marker_translation_holds_the_gap(glb, proxy):
    for m in ("pelvis", "l_elbow", "l_wrist"):
        t, v = glb.track(f"marker_{m}", "translation")
        assert v.shape == (F, 3)
        np.testing.assert_allclose(v, held(proxy, m), atol=1e-5)


def test_glb_volume(glb, proxy):
    a, b = held(proxy, "l_elbow"), held(proxy, "l_wrist")
    r = proxy.volumes[0].radius
    _, tr = glb.track("volume_l_forearm", "translation")
    _, q = glb.track("volume_l_forearm", "rotation")
    _, s = glb.track("volume_l_forearm", "scale")
    _, w = glb.track("volume_l_forearm", "weights")
    length = np.linalg.norm(b - a, axis=1)
    np.testing.assert_allclose(tr, a, atol=1e-5)
    np.testing.assert_allclose(s[:, 1], length, atol=1e-5)
    np.testing.assert_allclose(s[:, [0, 2]], r[:, [0, 0]], atol=1e-6)
    np.testing.assert_allclose(w, r[:, 1] / r[:, 0] - 1, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1, atol=1e-6)
    # The mesh, morphed and transformed as a viewer does, has radius r1 at the start and r2 at the end.
    (mesh_i,) = {glb.g.nodes[glb.nodes["volume_l_forearm"]].mesh}
    prim = glb.g.meshes[mesh_i].primitives[0]
    P = glb.data(prim.attributes.POSITION).astype(float)
    D = glb.data(_target_position(prim.targets[0])).astype(float)
    for k in range(F):
        local = (P + w[k] * D) * s[k]
        world = local @ Rotation.from_quat(q[k]).as_matrix().T + tr[k]
        u = (b[k] - a[k]) / length[k]
        along = (world - a[k]) @ u
        dist = np.linalg.norm(world - a[k] - along[:, None] * u, axis=1)
        ring = dist > 1e-6  # not the cap centres
        at_start, at_end = ring & (np.abs(along) < 1e-5), ring & (np.abs(along - length[k]) < 1e-5)
        assert at_start.sum() == 32 and at_end.sum() == 32
        np.testing.assert_allclose(dist[at_start], r[k, 0], atol=1e-5)
        np.testing.assert_allclose(dist[at_end], r[k, 1], atol=1e-5)


def test_glb_sphere(glb, proxy):
    _, tr = glb.track("sphere_l_elbow", "translation")
    _, s = glb.track("sphere_l_elbow", "scale")
    np.testing.assert_allclose(tr, held(proxy, "l_elbow"), atol=1e-5)
    np.testing.assert_allclose(s, np.repeat(proxy.spheres[0].radius[:, None], 3, axis=1), atol=1e-6)


def test_glb_camera(glb, proxy):
    cam = proxy.camera
    node = glb.g.nodes[glb.nodes["camera"]]
    persp = glb.g.cameras[node.camera].perspective
    assert persp.yfov == pytest.approx(2 * np.arctan(SIZE[1] / (2 * 800.0)))
    assert persp.aspectRatio == pytest.approx(SIZE[0] / SIZE[1])
    assert (persp.znear, persp.zfar) == (0.05, 1000.0)
    _, C = glb.track("camera", "translation")
    _, q = glb.track("camera", "rotation")
    np.testing.assert_allclose(C, cam.centers(), atol=1e-5)
    X = np.array([[0.2, 1.1, 0.1], [0.6, 0.9, -0.3]])  # in front of the camera in every frame
    Xc = cam.to_camera(np.repeat(X[None], F, axis=0))
    assert (Xc[..., 2] > 0).all()
    for k in range(F):
        Rn = Rotation.from_quat(q[k]).as_matrix()  # glTF camera → world
        p = (X - C[k]) @ Rn  # world → glTF camera (row vectors: Rnᵀ (X − C))
        assert (p[:, 2] < 0).all()
        np.testing.assert_allclose(p, Xc[k] * [1, -1, -1], atol=1e-5)




def test_glb_khronos_validator(glb_path):
    report = run_gltf_validator(glb_path)
    for m in report["messages"]:
        print(f"glTF validator {m['severity']} {m['code']} {m.get('pointer', '')}: {m['message']}")
    assert report["numErrors"] == 0, report["messages"]


def test_glb_khronos_validator_sees_errors(tmp_path, glb_path):
    bad = tmp_path / "bad.glb"
    bad.write_bytes(glb_path.read_bytes()[:200])
    assert run_gltf_validator(bad)["numErrors"] > 0


# ------------------------------------------------------------------------------------------ USD


@pytest.fixture(scope="module", params=["proxy.usdc", "proxy.usda"])
def stage(request, proxy, tmp_path_factory):
    path = tmp_path_factory.mktemp("usd") / request.param
    write_proxy_usd(proxy, path)
    head = path.read_bytes()[:8]
    assert head == (b"PXR-USDC" if path.suffix == ".usdc" else b"#usda 1.")
    return Usd.Stage.Open(str(path))


def test_usdc_and_usda_hold_the_same_samples(proxy, tmp_path):
    """The binary crate and the text file are one stage: every attribute's samples are equal."""
    stages = []
    for name in ("proxy.usdc", "proxy.usda"):
        write_proxy_usd(proxy, tmp_path / name)
        stages.append(Usd.Stage.Open(str(tmp_path / name)))
    a, b = stages
    paths = [p.GetPath() for p in a.Traverse()]
    assert paths == [p.GetPath() for p in b.Traverse()] and len(paths) >= 8
    for path in paths:
        for attr in a.GetPrimAtPath(path).GetAttributes():
            other = b.GetPrimAtPath(path).GetAttribute(attr.GetName())
            assert attr.GetTimeSamples() == other.GetTimeSamples(), attr.GetPath()
            for t in attr.GetTimeSamples()[:: max(1, F // 5)] or [Usd.TimeCode.Default()]:
                va, vb = attr.Get(t), other.Get(t)
                if va != vb:  # numbers: equal to the text's printed precision
                    np.testing.assert_allclose(np.array(va, float), np.array(vb, float), rtol=1e-6, atol=1e-9)


def test_usd_suffix_is_checked(proxy, tmp_path):
    with pytest.raises(ValueError, match="usdc"):
        write_proxy_usd(proxy, tmp_path / "proxy.abc")
    assert list(tmp_path.iterdir()) == []


def test_usd_metadata(stage, proxy):
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == FPS and stage.GetFramesPerSecond() == FPS
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, F - 1)
    assert stage.GetDefaultPrim().GetPath() == "/proxy"
    data = stage.GetRootLayer().customLayerData
    assert data["generator"] == "celproxy" and list(data["markers"]) == list(proxy.markers)
    assert set(data["skipped"]) == {"marker_r_wrist", "volume_r_forearm"}
    assert not stage.GetPrimAtPath("/proxy/markers/r_wrist").IsValid()
    assert not stage.GetPrimAtPath("/proxy/volumes/r_forearm").IsValid()


def test_usd_marker_translate(stage, proxy):
    for m in ("pelvis", "l_elbow", "l_wrist"):
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(f"/proxy/markers/{m}"))
        (op,) = xf.GetOrderedXformOps()
        assert op.GetOpType() == UsdGeom.XformOp.TypeTranslate
        assert op.GetTimeSamples() == list(range(F))
        got = np.array([op.Get(Usd.TimeCode(k)) for k in range(F)])
        np.testing.assert_allclose(got, held(proxy, m), atol=1e-9)


def test_usd_volume_radii(stage, proxy):
    cyl = UsdGeom.Cylinder_1(stage.GetPrimAtPath("/proxy/volumes/l_forearm"))
    assert cyl and cyl.GetAxisAttr().Get() == UsdGeom.Tokens.y
    prim = cyl.GetPrim()
    assert (prim.GetAttribute("celproxy:start").Get(), prim.GetAttribute("celproxy:end").Get()) == ("l_elbow", "l_wrist")
    a, b = held(proxy, "l_elbow"), held(proxy, "l_wrist")
    r = proxy.volumes[0].radius
    assert cyl.GetHeightAttr().GetTimeSamples() == list(range(F))
    for k in range(F):
        t = Usd.TimeCode(k)
        M = np.array(cyl.ComputeLocalToWorldTransform(t)).T  # Gf row vectors → column convention
        h = cyl.GetHeightAttr().Get(t)
        ends = (M @ np.array([[0, -h / 2, 0, 1], [0, h / 2, 0, 1]]).T).T[:, :3]
        np.testing.assert_allclose(ends, [a[k], b[k]], atol=1e-6)  # bottom at the start marker
        np.testing.assert_allclose([cyl.GetRadiusBottomAttr().Get(t), cyl.GetRadiusTopAttr().Get(t)], r[k], atol=1e-9)
        side = (M @ np.array([1.0, -h / 2, 0.0, 1.0]))[:3] - a[k]  # a point on the bottom rim, radius 1 unscaled
        assert np.linalg.norm(side) == pytest.approx(1.0, abs=1e-6) and abs(side @ (b[k] - a[k])) < 1e-6
    box = UsdGeom.BBoxCache(Usd.TimeCode(0), [UsdGeom.Tokens.default_]).ComputeWorldBound(prim).ComputeAlignedRange()
    lo, hi = np.array(box.GetMin()), np.array(box.GetMax())
    assert (lo <= np.minimum(a[0], b[0]) + 1e-6).all() and (hi >= np.maximum(a[0], b[0]) - 1e-6).all()


def test_usd_sphere(stage, proxy):
    sph = UsdGeom.Sphere(stage.GetPrimAtPath("/proxy/spheres/l_elbow"))
    assert sph
    radius = [sph.GetRadiusAttr().Get(Usd.TimeCode(k)) for k in range(F)]
    assert sph.GetRadiusAttr().GetTimeSamples() == list(range(F)) or np.ptp(proxy.spheres[0].radius) == 0
    np.testing.assert_allclose(radius, proxy.spheres[0].radius)
    (op,) = sph.GetOrderedXformOps()
    np.testing.assert_allclose([op.Get(Usd.TimeCode(k)) for k in range(F)], held(proxy, "l_elbow"))


def test_usd_camera_reproduces_the_projection(stage, proxy):
    ucam = UsdGeom.Camera(stage.GetPrimAtPath("/proxy/camera"))
    assert ucam
    w, h = SIZE
    focal = ucam.GetFocalLengthAttr().Get()
    assert focal / ucam.GetHorizontalApertureAttr().Get() * w == pytest.approx(800.0)
    assert focal / ucam.GetVerticalApertureAttr().Get() * h == pytest.approx(800.0)
    assert tuple(ucam.GetClippingRangeAttr().Get()) == pytest.approx((0.05, 1000.0))
    X = np.array([[0.2, 1.1, 0.1], [0.6, 0.9, -0.3], [-0.4, 1.6, 0.5]])
    want = proxy.camera.project(np.repeat(X[None], F, axis=0))
    for k in range(F):
        gcam = ucam.GetCamera(Usd.TimeCode(k))
        fr = gcam.frustum
        M = fr.ComputeViewMatrix() * fr.ComputeProjectionMatrix()
        for x, px in zip(X, want[k]):
            ndc = M.Transform(Gf.Vec3d(*x))
            got = ((ndc[0] + 1) / 2 * w, (1 - ndc[1]) / 2 * h)
            assert got == pytest.approx(tuple(px), abs=1e-3)
        np.testing.assert_allclose(np.array(gcam.transform.ExtractTranslation()), proxy.camera.centers()[k], atol=1e-9)


# ------------------------------------------------------------------------------- failure modes


@pytest.mark.parametrize("writer, name", [(write_proxy_glb, "proxy.glb"), (write_proxy_usd, "proxy.usdc")])
def test_failed_write_leaves_the_directory_unchanged(tmp_path, monkeypatch, proxy, writer, name):
    target = tmp_path / name
    target.write_bytes(b"old")
    before = sorted(os.listdir(tmp_path))

    def boom(fd):
        raise OSError("disk full (test)")

    monkeypatch.setattr(os, "fsync", boom)  # after the data went into the temporary file
    with pytest.raises(OSError, match="disk full"):
        writer(proxy, target)
    assert sorted(os.listdir(tmp_path)) == before
    assert target.read_bytes() == b"old"


@pytest.mark.parametrize("writer", [write_proxy_glb, write_proxy_usd])
def test_bad_proxy_writes_nothing(tmp_path, proxy, writer):
    bad = Proxy(
        proxy.markers,
        proxy.fps,
        proxy.image_size,
        proxy.camera,
        proxy.points,
        proxy.filled,
        proxy.prior_frames,
        volumes=(Volume("tail", "pelvis", "tail_tip", proxy.volumes[0].radius),),
    )
    with pytest.raises(ValueError, match="tail_tip"):
        writer(bad, tmp_path / ("out.glb" if writer is write_proxy_glb else "out.usdc"))
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("writer, name", [(write_proxy_glb, "static.glb"), (write_proxy_usd, "static.usdc")])
def test_static_camera_and_zero_radius(tmp_path, proxy, writer, name):
    cam = proxy.camera
    static = Camera(cam.K[0], cam.R[0], cam.t[0], cam.image_size)
    radius = proxy.volumes[0].radius.copy()
    radius[1, 0] = 0.0
    p = Proxy(
        proxy.markers,
        proxy.fps,
        proxy.image_size,
        static,
        proxy.points,
        proxy.filled,
        proxy.prior_frames,
        volumes=(Volume("l_forearm", "l_elbow", "l_wrist", radius),),
    )
    writer(p, tmp_path / name)
    if name.endswith(".glb"):
        g = Glb(tmp_path / name)
        _, C = g.track("camera", "translation")
        np.testing.assert_allclose(C, np.repeat(static.centers(), F, axis=0), atol=1e-5)
        _, w = g.track("volume_l_forearm", "weights")
        assert np.isfinite(w).all()
        if _validator_missing() is None or os.environ.get("CI"):
            assert run_gltf_validator(tmp_path / name)["numErrors"] == 0
    else:
        st = Usd.Stage.Open(str(tmp_path / name))
        cyl = UsdGeom.Cylinder_1(st.GetPrimAtPath("/proxy/volumes/l_forearm"))
        assert cyl.GetRadiusBottomAttr().Get(Usd.TimeCode(1)) == 0.0
        assert cyl.GetRadiusBottomAttr().Get(Usd.TimeCode(0)) == pytest.approx(radius[0, 0])
        ucam = UsdGeom.Camera(st.GetPrimAtPath("/proxy/camera"))
        assert not ucam.GetFocalLengthAttr().ValueMightBeTimeVarying()


def test_blender_imports_the_usdc_volumes_where_they_are(proxy, tmp_path):
    """Blender's own USD importer (4.5) reads proxy.usdc: each tapered cylinder's ends on its markers
    with radii r₁, r₂, each marker where it is, and the sphere (its centre composed from its marker by
    an internal reference) on its marker with its radius, in every frame."""
    need_blender()
    import json
    import subprocess
    import sys

    path = tmp_path / "proxy.usdc"
    write_proxy_usd(proxy, path)
    res = subprocess.run([sys.executable, str(TESTS / "blender" / "usd_probe.py"), str(path), str(tmp_path / "seen.json")],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    seen = json.loads((tmp_path / "seen.json").read_text())
    assert len(seen["frames"]) == F
    a, b = held(proxy, "l_elbow"), held(proxy, "l_wrist")
    r = proxy.volumes[0].radius
    for k in range(F):
        row = seen["frames"][str(k)]  # the stage starts at time code 0, Blender's scene at frame 0
        np.testing.assert_allclose(row["l_elbow"][0], a[k], atol=1e-5)
        v = np.array(row["l_forearm"])
        u = (b[k] - a[k]) / np.linalg.norm(b[k] - a[k])
        along = (v - a[k]) @ u
        dist = np.linalg.norm(v - a[k] - along[:, None] * u, axis=1)
        bottom, top = np.abs(along) < 1e-4, np.abs(along - np.linalg.norm(b[k] - a[k])) < 1e-4
        assert bottom.any() and top.any() and (bottom | top).all()
        assert dist[bottom].max() == pytest.approx(r[k, 0], abs=1e-4)
        assert dist[top].max() == pytest.approx(r[k, 1], abs=1e-4)
        (sphere,) = [np.array(v) for name, v in row.items() if name.startswith("l_elbow") and len(v) > 1]
        np.testing.assert_allclose(sphere.mean(axis=0), a[k], atol=1e-4)
        np.testing.assert_allclose(np.linalg.norm(sphere - a[k], axis=1).max(), proxy.spheres[0].radius[k], atol=1e-4)


# ------------------------------------------------------------------------------- written aside


def test_usd_written_aside_is_the_same_stage(proxy, tmp_path):
    """The child process writes the byte-for-byte same crate as write_proxy_usd, while the block runs."""
    from celproxy.io.usd import usd_written_aside

    write_proxy_usd(proxy, tmp_path / "here.usdc")
    with usd_written_aside(proxy, tmp_path / "aside.usdc"):
        (tmp_path / "beside.txt").write_text("written meanwhile")
    assert (tmp_path / "aside.usdc").read_bytes() == (tmp_path / "here.usdc").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["aside.usdc", "beside.txt", "here.usdc"]


def test_usd_written_aside_reports_the_childs_reason(proxy, tmp_path):
    from celproxy.io.usd import usd_written_aside

    with pytest.raises(OSError, match=r"proxy.abc: .*usdc"):
        with usd_written_aside(proxy, tmp_path / "proxy.abc"):
            pass
    assert list(tmp_path.iterdir()) == []


def test_usd_written_aside_is_stopped_when_the_block_fails(proxy, tmp_path):
    """An error among the other files stops the child: no USD file, no error of its own."""
    from celproxy.io.usd import usd_written_aside

    with pytest.raises(RuntimeError, match="another writer failed"):
        with usd_written_aside(proxy, tmp_path / "proxy.usdc"):
            raise RuntimeError("another writer failed")
    assert not (tmp_path / "proxy.usdc").exists()


def test_write_exports_aside_or_not_writes_the_same_files(proxy, tmp_path):
    from celproxy.io.exports import write_exports

    names = {}
    for aside in (False, True):
        folder = tmp_path / str(aside)
        folder.mkdir()
        names[aside] = write_exports(proxy, None, folder, aside=aside)
        assert sorted(p.name for p in folder.iterdir()) == sorted(names[aside])
    assert names[True] == names[False] == ["proxy.glb", "proxy.usdc"]
    for n in names[True]:
        assert (tmp_path / "True" / n).read_bytes() == (tmp_path / "False" / n).read_bytes()
