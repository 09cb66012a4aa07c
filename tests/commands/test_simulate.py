"""celproxy simulate (issue 7): the Blender scene, its camera, the skirt bake and the render passes.

Blender runs in subprocesses (``bpy`` 4.5 from the ``blender`` extra). The tests that need it skip
without it, except under CI, where they fail.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import TESTS, need_blender
from PIL import Image

from celproxy.blender.convert import blender_camera, from_blender, limb_frames, to_blender
from celproxy.blender.passes import linear_to_srgb, passes_from_raw
from celproxy.blender.recipes import available, load
from celproxy.commands.simulate import run_simulate
from celproxy.core.camera import Camera, intrinsics, look_at
from celproxy.errors import InputError
from celproxy.proxies.geometry import depth_inside_cylinder


@pytest.fixture(scope="module")
def solved(tmp_path_factory, sample_dir):
    """The bundled sample solved (levels 1 and 2) with the camera estimated per frame: a moving camera."""
    from celproxy.commands.solve import run_solve

    out = tmp_path_factory.mktemp("solve") / "solve"
    run_solve(sample_dir / "drawing.json", sample_dir / "prior_walk_06_01.bvh", out, levels=("points", "volumes"))
    return out


@pytest.fixture(scope="module")
def proxy(solved):
    from celproxy.io.proxy_json import read_proxy

    return read_proxy(solved / "proxy.json")


# ------------------------------------------------------------------------------ without Blender

def test_world_and_camera_conversion_roundtrip():
    X = np.array([[0.3, 1.2, -2.0], [1.0, 0.0, 0.0]])
    assert np.allclose(from_blender(to_blender(X)), X)
    assert np.allclose(to_blender([0.0, 1.0, 0.0]), [0.0, 0.0, 1.0])  # celproxy's up is Blender's +Z
    R, t = look_at(np.array([3.0, 1.5, 4.0]), np.array([0.0, 1.0, 0.0]))
    K = intrinsics(700.0, (640, 480), principal=(300.0, 250.0))
    bc = blender_camera(K[None], R[None], t[None], (640, 480))
    M = bc.matrix[0]
    assert np.allclose(M.T @ M, np.eye(3)) and np.isclose(np.linalg.det(M), 1.0)
    assert np.allclose(from_blender(bc.location[0]), [3.0, 1.5, 4.0])
    # Blender's camera looks down its local -Z: towards the target
    fwd = from_blender(M @ [0.0, 0.0, -1.0])
    assert np.allclose(fwd, R[2])
    assert np.isclose(bc.lens[0], 700.0 * 36.0 / 640)
    assert np.isclose(bc.shift_x[0], (320 - 300) / 640) and np.isclose(bc.shift_y[0], (250 - 240) / 640)
    assert bc.sensor_fit == "HORIZONTAL"
    assert blender_camera(K[None], R[None], t[None], (480, 640)).sensor_fit == "VERTICAL"


def test_non_square_pixels_are_refused():
    K = intrinsics(700.0, (640, 480))
    K[1, 1] = 760.0
    with pytest.raises(InputError, match="not square"):
        blender_camera(K[None], np.eye(3)[None], np.zeros((1, 3)), (640, 480))


def test_limb_frames_point_local_z_along_the_limb():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    b[3] = a[3] + [2.0, 0.0, 0.0]  # along X: the other reference axis
    loc, R, L = limb_frames(a, b)
    assert np.allclose(loc, a) and np.allclose(L, np.linalg.norm(b - a, axis=1))
    assert np.allclose(np.einsum("fij,fj->fi", R, np.tile([0, 0, 1.0], (20, 1))) * L[:, None], b - a)
    assert np.allclose(np.einsum("fji,fjk->fik", R, R), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)


def test_depth_inside_cylinder():
    a, b = np.zeros(3), np.array([0.0, 1.0, 0.0])
    X = np.array([[0.0, 0.5, 0.0], [0.05, 0.5, 0.0], [0.2, 0.5, 0.0], [0.0, -0.1, 0.0], [0.0, 0.98, 0.0]])
    d = depth_inside_cylinder(X, a, b, 0.1, 0.1)
    assert np.allclose(d, [0.1, 0.05, 0.0, 0.0, 0.02])
    # tapered: radius 0.2 at a, 0 at b; at the middle 0.1
    assert np.isclose(depth_inside_cylinder(np.array([[0.04, 0.5, 0.0]]), a, b, 0.2, 0.0)[0], 0.06)


def test_passes_from_raw():
    H, W = 3, 4
    a = np.zeros((H, W), np.float32)
    a[1, 1], a[1, 2] = 1.0, 0.5
    rgb = np.zeros((H, W, 3), np.float32)
    rgb[1, 1] = [0.5, 0.25, 1.0]
    rgb[1, 2] = [0.25, 0.0, 0.1]  # premultiplied by 0.5: straight (0.5, 0, 0.2)
    z = np.full((H, W), 1e10, np.float32)
    z[1, 1], z[1, 2] = 2.0, 3.0
    ch = {"ViewLayer.Combined.R": rgb[..., 0], "ViewLayer.Combined.G": rgb[..., 1], "ViewLayer.Combined.B": rgb[..., 2],
          "ViewLayer.Combined.A": a, "ViewLayer.Depth.Z": z}
    beauty, depth, mask = passes_from_raw(ch)
    assert beauty.shape == (H, W, 4) and beauty.dtype == np.uint8
    assert mask[1, 1] == 255 and mask[1, 2] == 128 and mask.sum() == 255 + 128
    assert np.array_equal(beauty[..., 3], mask)
    assert tuple(beauty[1, 1, :3]) == tuple(np.round(linear_to_srgb(np.array([0.5, 0.25, 1.0])) * 255).astype(int))
    assert tuple(beauty[1, 2, :3]) == tuple(np.round(linear_to_srgb(np.array([0.5, 0.0, 0.2])) * 255).astype(int))
    assert depth[1, 1] == 2.0 and depth[1, 2] == 3.0 and np.isinf(depth).sum() == H * W - 2
    assert np.isclose(linear_to_srgb(np.array(0.5)), 0.735357, atol=1e-5)


def test_recipes_are_listed_and_unknown_ones_refused():
    names = available()
    assert {"skirt", "scarves", "balloon", "balls"} <= set(names)
    assert all(isinstance(d, str) and len(d) > 10 for d in names.values())
    assert callable(load("skirt").build)
    with pytest.raises(InputError, match="unknown recipe 'cape'.*skirt"):
        load("cape")


def test_simulate_refuses_bad_input_before_blender(tmp_path, solved):
    with pytest.raises(InputError, match="no proxy.json"):
        run_simulate(tmp_path, "skirt", tmp_path / "out")
    doc = json.loads((solved / "proxy.json").read_text())
    doc["volumes"], doc["spheres"] = [], []
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "proxy.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="no collision volumes"):
        run_simulate(tmp_path / "p", "skirt", tmp_path / "out")
    with pytest.raises(InputError, match="frame 99 is outside"):
        run_simulate(solved, "skirt", tmp_path / "out", frames=[0, 99])
    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not written by celproxy"):
        run_simulate(solved, "skirt", user)
    assert (user / "notes.txt").read_text() == "mine"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("damage, match, field", [
    (lambda d: d["volumes"][0]["radius"][3].__setitem__(0, -0.05), "expected a radius > 0 m, found -0.05", "volumes[0].radius"),
    (lambda d: d["spheres"][0]["radius"].__setitem__(2, None), "expected a radius > 0 m, found null", "spheres[0].radius"),
    (lambda d: d["points"][4][0].__setitem__(1, float("nan")), "expected a finite number", "points"),
    (lambda d: d["points"][4][0].__setitem__(1, 10 ** 400), "digits", None),
    (lambda d: d.__setitem__("fps", 1e300), "expected a frame rate", "fps"),
])
def test_simulate_validates_the_proxy_like_every_command(tmp_path, solved, damage, match, field):
    doc = json.loads((solved / "proxy.json").read_text())
    damage(doc)
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "proxy.json").write_text(json.dumps(doc))  # Python writes NaN as a NaN token
    with pytest.raises(InputError, match=match) as exc:
        run_simulate(tmp_path / "p", "skirt", tmp_path / "out")
    assert exc.value.field == field and exc.value.source.endswith("proxy.json")
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------- with Blender

def test_only_what_is_rendered_is_baked(tmp_path, solved):
    need_blender()
    res = run_simulate(solved, "skirt", tmp_path / "out", samples=1, resolution=10, frames=[1])
    assert res.baked == 2 and res.rendered == (1,)
    assert np.load(tmp_path / "out" / "elements.npz")["skirt"].shape[0] == 2
    sim = json.loads((tmp_path / "out" / "sim.json").read_text())
    assert sim["bake"]["frames"] == 2


def test_blender_camera_puts_each_point_on_its_drawn_marker(tmp_path, proxy, solved, sample_dir):
    """Rendering a small sphere at each level-1 point through the exported (per-frame, estimated)
    camera puts it on the drawn marker within 0.5 px."""
    need_blender()
    from celproxy.io.drawing_json import read_drawing

    assert not proxy.camera.is_static, "the estimated camera should move, so that its animation is tested"
    drawing = read_drawing(sample_dir / "drawing.json")
    frames = [0, proxy.n_frames // 2, proxy.n_frames - 1]
    out = tmp_path / "centroids.json"
    res = subprocess.run([sys.executable, str(TESTS / "blender" / "camera_probe.py"), str(solved / "proxy.json"), str(out),
                          *map(str, frames)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    cents = json.loads(out.read_text())
    errors = []
    for f in frames:
        drawn = drawing.points[f]
        for k, m in enumerate(drawing.markers):
            if not np.isfinite(drawn[k]).all():
                continue
            # markers drawn on top of each other (a side view) share pixels: only isolated ones are measured
            others = np.delete(drawn, k, axis=0)
            if np.nanmin(np.linalg.norm(others - drawn[k], axis=1)) < 8.0:
                continue
            assert m in cents[str(f)], f"frame {f}: no pixels of the sphere at {m}"
            x, y, n = cents[str(f)][m]
            assert n >= 9, f"frame {f}, {m}: the sphere covers only {n} pixels"
            errors.append(np.hypot(x - drawn[k, 0], y - drawn[k, 1]))
    assert len(errors) >= 20
    print(f"\ncamera export: {len(errors)} markers, centroid error median {np.median(errors):.3f} px, max {max(errors):.3f} px")
    assert max(errors) < 0.5


@pytest.fixture(scope="module")
def skirt_sim(tmp_path_factory, solved):
    need_blender()
    out = tmp_path_factory.mktemp("sim") / "skirt"
    res = run_simulate(solved, "skirt", out, samples=4, frames=[5, 20, 47])  # the last frame: all are baked
    return out, res


LEGS = ("l_thigh", "r_thigh", "l_shin", "r_shin", "l_foot", "r_foot")


def test_skirt_stays_outside_the_legs_and_moves(skirt_sim, proxy):
    out, res = skirt_sim
    assert res.frames == proxy.n_frames and res.baked == proxy.n_frames and res.bake_s > 0
    V = np.load(out / "elements.npz")["skirt"]
    assert V.shape[0] == proxy.n_frames and np.isfinite(V).all()
    deepest = 0.0
    for f in range(proxy.n_frames):
        for v in proxy.volumes:
            if v.name in LEGS:
                d = depth_inside_cylinder(V[f], proxy.point(v.start)[f], proxy.point(v.end)[f], *v.radius[f])
                deepest = max(deepest, float(d.max()))
    print(f"\nskirt: deepest cloth vertex inside a leg cylinder over {proxy.n_frames} frames: {deepest * 100:.2f} cm")
    assert deepest < 0.01
    # not rigid: in the hips' own frame, the hem moves over the walk
    pelvis, lhip, rhip, neck = (proxy.point(m) for m in ("pelvis", "l_hip", "r_hip", "neck"))
    z = neck - pelvis
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    x = lhip - rhip
    x -= np.sum(x * z, axis=1, keepdims=True) * z
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    frame = np.stack([x, np.cross(z, x), z], axis=-1)
    local = np.einsum("fji,fvj->fvi", frame, V - pelvis[:, None])
    spread = local.std(axis=0)  # per vertex, over time
    print(f"skirt: vertices move in the hips' frame by up to {np.linalg.norm(spread, axis=1).max() * 100:.1f} cm (std)")
    assert np.linalg.norm(spread, axis=1).max() > 0.02
    # ... and it is carried along by the body: its centre stays near the pelvis
    assert np.linalg.norm(V.mean(axis=1) - pelvis, axis=1).max() < 0.5


def test_render_passes(skirt_sim, proxy, sample_dir):
    from celproxy.io.exr import read_depth_exr
    from celproxy.io.sim_json import read_sim

    out, res = skirt_sim
    sim = read_sim(out)
    assert sim.frame_indices == (5, 20, 47) and res.rendered == (5, 20, 47)
    assert Path(sim.scene).is_file() and sim.recipe == "skirt"
    W, H = proxy.image_size
    depths = proxy.camera.frames(proxy.n_frames).depth(proxy.points)
    for fr in sim.frames:
        beauty = np.asarray(Image.open(fr.beauty))
        mask = np.asarray(Image.open(fr.mask))
        depth = read_depth_exr(fr.depth, shape=(H, W))
        assert beauty.shape == (H, W, 4) and mask.shape == (H, W)
        assert np.array_equal(beauty[..., 3], mask)
        assert (mask > 0).sum() > 500, "the skirt should cover part of the image"
        assert not np.isfinite(depth[mask == 0]).any(), "depth must be inf where nothing was rendered"
        assert np.isfinite(depth[mask == 255]).mean() > 0.99, "depth must be finite where the skirt covers the pixel"
        # the skirt is around the hips: its depth within half a metre of the pelvis's
        pelvis_z = depths[fr.frame, proxy.markers.index("pelvis")]
        assert abs(np.median(depth[mask > 0]) - pelvis_z) < 0.5


def test_blender_depth_is_the_proxy_cameras_z(skirt_sim, proxy):
    """Blender's depth pass is camera-space z in metres under celproxy's camera: at the pixel each
    skirt vertex projects to, the rendered depth is never behind the vertex, and equals it for the
    visible ones."""
    from celproxy.io.exr import read_depth_exr
    from celproxy.io.sim_json import read_sim

    out, _ = skirt_sim
    V = np.load(out / "elements.npz")["skirt"]
    cam = proxy.camera.frames(proxy.n_frames)
    W, H = proxy.image_size
    visible = total = 0
    for fr in read_sim(out).frames:
        zr = read_depth_exr(fr.depth)
        covered = np.asarray(Image.open(fr.mask)) == 255
        one = Camera(K=cam.K[fr.frame:fr.frame + 1], R=cam.R[fr.frame:fr.frame + 1], t=cam.t[fr.frame:fr.frame + 1],
                     image_size=cam.image_size)
        x = one.project(V[fr.frame][None])[0]
        z = one.depth(V[fr.frame][None])[0]
        i, j = np.floor(x[:, 1]).astype(int), np.floor(x[:, 0]).astype(int)
        inside = (i >= 0) & (i < H) & (j >= 0) & (j < W)
        i, j, z = i[inside], j[inside], z[inside]
        seen = covered[i, j] & np.isfinite(zr[i, j])
        # (a few vertices on the silhouette share their pixel with the skirt's far side)
        assert (zr[i, j][seen] <= z[seen] + 0.02).mean() > 0.95, "Blender's depth puts the skirt behind its vertices"
        close = np.abs(zr[i, j][seen] - z[seen]) < 0.01
        visible += int(close.sum())
        total += int(seen.sum())
    print(f"\ndepth pass: {visible} of {total} skirt vertices (on covered pixels) within 1 cm of Blender's depth")
    assert visible > 0.3 * total


def test_simulate_cli_and_scene_opens_in_blender(skirt_sim, proxy):
    """scene.blend opens in Blender with the baked cloth: frame 30's skirt matches elements.npz."""
    out, _ = skirt_sim
    script = (
        "import sys, bpy, numpy as np\n"
        f"bpy.ops.wm.open_mainfile(filepath={str(out / 'scene.blend')!r})\n"
        "sc = bpy.context.scene; sc.frame_set(31)\n"
        "ob = bpy.data.objects['skirt'].evaluated_get(bpy.context.evaluated_depsgraph_get())\n"
        "me = ob.to_mesh(); co = np.empty(len(me.vertices) * 3); me.vertices.foreach_get('co', co)\n"
        "M = np.array(ob.matrix_world); co = co.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]\n"
        f"np.save({str(out.parent / 'f30.npy')!r}, co)\n"
        "print('cameras', [o.name for o in bpy.data.objects if o.type == 'CAMERA'], sc.frame_end)\n"
    )
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    assert f"cameras ['camera'] {proxy.n_frames}" in res.stdout
    co = from_blender(np.load(out.parent / "f30.npy"))
    V = np.load(out / "elements.npz")["skirt"][30]
    assert np.abs(co - V).max() < 1e-4


def test_composite_of_the_skirt_keeps_the_depth_order(skirt_sim, proxy, sample_dir, tmp_path):
    """Over the real Blender render: the drawing's lines are covered where Blender's depth pass puts the
    skirt in front of the limb they belong to, and the composite is the drawing wherever nothing was
    rendered. (Lines in front of an element are checked pixel-exact in test_composite.py; in this walk
    the near arm hangs inside the skirt's flare, so few lines are clearly in front.)"""
    from celproxy.commands.composite import run_composite
    from celproxy.io.drawing_json import read_drawing
    from celproxy.io.exr import read_depth_exr

    out, _ = skirt_sim
    comp = run_composite(sample_dir / "drawing.json", out, tmp_path / "comp", video="none")
    drawing = read_drawing(sample_dir / "drawing.json")
    depth = proxy.camera.frames(proxy.n_frames).depth(proxy.points)
    W, H = drawing.image_size
    yy, xx = np.mgrid[0:H, 0:W] + 0.5
    counts = {"front": [0, 0], "behind": [0, 0]}  # [agree, total]
    for f, img_path in zip(comp.frames, comp.images):
        ink = np.asarray(Image.open(drawing.images[f]).convert("L")) < 80
        res = np.asarray(Image.open(img_path).convert("RGB")).max(axis=2) < 120  # still dark
        mask = np.asarray(Image.open(out / "render" / f"mask_{f + 1:04d}.png")) == 255
        zr = read_depth_exr(out / "render" / f"depth_{f + 1:04d}.exr")
        # each ink pixel near a limb takes the depth of the nearest limb's segment at its closest point
        # (an independent, simple version of the drawing's depth), compared with Blender's depth
        from celproxy.core.markers import LIMBS

        best = np.full((H, W), np.inf)
        zh = np.full((H, W), np.nan)
        for limb in LIMBS:
            a, b = (drawing.points[f, drawing.markers.index(m)] for m in (limb.start, limb.end))
            if not (np.isfinite(a).all() and np.isfinite(b).all()):
                continue
            za, zb = (depth[f, proxy.markers.index(m)] for m in (limb.start, limb.end))
            d = b - a
            t = np.clip(((xx - a[0]) * d[0] + (yy - a[1]) * d[1]) / max(d @ d, 1e-9), 0, 1)
            dist = np.hypot(xx - a[0] - t * d[0], yy - a[1] - t * d[1])
            closer = dist < best
            best[closer], zh[closer] = dist[closer], (za + t * (zb - za))[closer]
        sel = ink & mask & (best <= 12.0)
        gap = zr[sel] - zh[sel]
        clear = np.abs(gap) >= 0.05  # too close to call: the drawing's depth is only linear along a limb
        kept = res[sel][clear]
        front = gap[clear] > 0
        counts["front"][0] += int(kept[front].sum())
        counts["front"][1] += int(front.sum())
        counts["behind"][0] += int((~kept[~front]).sum())
        counts["behind"][1] += int((~front).sum())
        untouched = np.asarray(Image.open(out / "render" / f"mask_{f + 1:04d}.png")) == 0
        src_rgb = np.asarray(Image.open(drawing.images[f]).convert("RGB"))
        assert np.array_equal(np.asarray(Image.open(img_path).convert("RGB"))[untouched], src_rgb[untouched])
    print(f"\ncomposite over Blender's render: lines in front of the skirt kept {counts['front'][0]}/{counts['front'][1]}, "
          f"lines behind it covered {counts['behind'][0]}/{counts['behind'][1]}")
    agree, total = counts["behind"]
    assert total >= 200 and agree >= 0.95 * total


def test_a_recipe_that_cannot_be_built_says_why(tmp_path, solved):
    """A proxy without a pelvis (CharacterGAN imports have none): the skirt fails with the reason,
    as one InputError, and writes nothing."""
    need_blender()
    doc = json.loads((solved / "proxy.json").read_text())
    k = doc["markers"].index("pelvis")
    doc["markers"].pop(k)
    for key in ("points", "filled"):
        for row in doc[key]:
            row.pop(k)
    doc["volumes"] = [v for v in doc["volumes"] if "pelvis" not in (v["from"], v["to"])]
    doc["spheres"] = [s for s in doc["spheres"] if s["at"] != "pelvis"]
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "proxy.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="recipe 'skirt': the skirt needs the markers pelvis"):
        run_simulate(tmp_path / "p", "skirt", tmp_path / "out", render=False)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("recipe", ["scarves", "balloon", "balls"])
def test_other_recipes_bake_and_behave(recipe, tmp_path, solved, proxy):
    """Each recipe bakes on the sample's proxy and does what it says (bake only, no render)."""
    need_blender()
    res = run_simulate(solved, recipe, tmp_path / recipe, render=False)
    assert res.rendered == () and res.notes
    E = np.load(tmp_path / recipe / "elements.npz")
    floor = np.nanmin([np.nanmin(proxy.point(v.end)[:, 1] - v.radius[:, 1]) for v in proxy.volumes])
    if recipe == "scarves":
        for side in ("l", "r"):
            V = E[f"scarf_{side}"]
            wrist = proxy.point(f"{side}_wrist")
            pinned = np.linalg.norm(V[:, :6].mean(axis=1) - wrist, axis=1)  # the pinned end (and its solidify copy)
            assert pinned.max() < 0.05, f"the {side} scarf's pinned end leaves the wrist by {pinned.max():.3f} m"
            n = V.shape[1] // 2  # the Solidify modifier appends a copy of every vertex
            tip = V[:, n - 3:n].mean(axis=1)
            # Blender's cloth bake differs from run to run (the same proxy baked three times: up to 0.57 m
            # apart, the tip below the wrist in 88-100 % of frames; 69 % in one CI run): a majority holds
            assert np.mean(tip[:, 1] < wrist[:, 1]) > 0.5, "a scarf should mostly hang below the wrist"
            length = 0.7 * (np.median(wrist[:, 1]) - floor)
            assert np.linalg.norm(tip - wrist, axis=1).max() < 1.1 * length, "a scarf must not stretch"
            assert tip[:, 1].min() > floor + 0.05, "a scarf should not drag on the ground"
            assert np.ptp(tip - wrist, axis=0).max() > 0.1, "the scarf's free end should swing"
    elif recipe == "balloon":
        V = E["balloon"]
        hand = proxy.point("r_wrist")
        top = V[:, 50:].mean(axis=1)  # the balloon's vertices (after the string's 50)
        rise = top[:, 1] - hand[:, 1]
        assert rise.min() > 0.2, f"the balloon should float above the hand (lowest {rise.min():.2f} m)"
        assert np.linalg.norm(V[:, 0] - hand, axis=1).max() < 0.02, "the string is held at the wrist"
        assert np.linalg.norm(top - hand, axis=1).max() < 0.8 + 0.13 + 0.1, "the string does not stretch"
    else:
        moved = [float(np.linalg.norm(E[k][-1].mean(axis=0) - E[k][0].mean(axis=0))) for k in E.files]
        assert len(moved) >= 2 and max(moved) > 0.2, f"no ball was kicked: {moved}"
        for k in E.files:
            assert E[k][..., 1].min() > floor - 0.02, f"{k} sank into the floor"
