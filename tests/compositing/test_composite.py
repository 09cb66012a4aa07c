"""Compositing renders back onto the drawing (paper §3.5; METHOD.md step 5; docs/compositing.md).

The synthetic scene: a 64×48 drawing of one horizontal left forearm (elbow at x = 12, wrist at x = 52,
row 24) at depth 3 m, seen by a camera at the world origin looking down +Z (R = I, f = 100 px). The
"render" is a red plane over rows 10..37, at 2.5 m (in front of the arm) on columns < 32 and 3.5 m
(behind it) on columns >= 32.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from celproxy.commands.composite import run_composite
from celproxy.compositing import COMPOSITE_SETTINGS, composite, drawing_depth, drawing_layer, figure_from_segmentation
from celproxy.compositing.blend import depth_test, to_uint8
from celproxy.core.camera import Camera
from celproxy.core.drawing import DrawnSequence
from celproxy.core.markers import LIMBS
from celproxy.errors import InputError
from celproxy.io.drawing_json import write_drawing
from celproxy.io.exr import read_depth_exr, write_depth_exr
from celproxy.io.proxy_json import write_proxy
from celproxy.io.sim_json import SimFrame, SimRun, read_sim, sim_to_dict, write_sim
from celproxy.proxies.model import Proxy, Volume

W, H = 64, 48
F_PX = 100.0
Z_ARM = 3.0
ROW = 24
X0, X1 = 12, 52
PLANE_ROWS = slice(10, 38)
SPLIT = 32
RED = np.array([255, 0, 0], np.uint8)


# ---------------------------------------------------------------- the synthetic scene

def line_drawing() -> np.ndarray:
    """(H, W) uint8: a 3-px black line on rows 23..25 with soft (gray 128) rows 22 and 26."""
    g = np.full((H, W), 255, np.uint8)
    g[ROW - 1:ROW + 2, X0:X1 + 1] = 0
    g[ROW - 2, X0:X1 + 1] = 128
    g[ROW + 2, X0:X1 + 1] = 128
    return g


def filled_drawing() -> np.ndarray:
    """(H, W, 4) uint8: a blue filled limb (rows 20..28) on transparency, its top row half-transparent."""
    a = np.zeros((H, W, 4), np.uint8)
    a[ROW - 4:ROW + 5, X0:X1 + 1] = (0, 0, 255, 255)
    a[ROW - 4, X0:X1 + 1, 3] = 128
    return a


def plane_render(near_left: bool = True, alpha: int = 255, split: int = SPLIT):
    """beauty (H, W, 4) uint8, depth (H, W) float32, mask (H, W) uint8 of the red plane."""
    beauty = np.zeros((H, W, 4), np.uint8)
    beauty[PLANE_ROWS, :, :3] = RED
    beauty[PLANE_ROWS, :, 3] = alpha
    depth = np.full((H, W), np.inf, np.float32)
    near, far = (2.5, 3.5) if near_left else (3.5, 2.5)
    depth[PLANE_ROWS, :split] = near
    depth[PLANE_ROWS, split:] = far
    return beauty, depth, beauty[..., 3].copy()


def _camera() -> Camera:
    K = np.array([[F_PX, 0, W / 2], [0, F_PX, H / 2], [0, 0, 1.0]])
    return Camera(K, np.eye(3), np.zeros(3), (W, H))


def _world(x: float, y: float, z: float) -> list[float]:
    """The world point (R = I, t = 0) that projects to pixel (x, y) at depth z."""
    return [(x - W / 2) * z / F_PX, (y - H / 2) * z / F_PX, z]


def make_scene(root: Path, *, style: str = "line", segmentation: bool = False, n_frames: int = 1,
               renders: list | None = None, depths: tuple[float, float] = (Z_ARM, Z_ARM)) -> tuple[Path, Path]:
    """Write drawing.json (+ frames) and a sim folder (+ proxy.json, renders); return their paths."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "frames").mkdir(exist_ok=True)
    images, segs = [], []
    for i in range(n_frames):
        img = line_drawing() if style == "line" else filled_drawing()
        p = root / "frames" / f"{i + 1:04d}.png"
        Image.fromarray(img).save(p)
        images.append(str(p))
        if segmentation:
            m = np.zeros((H, W), np.uint8)  # a white-on-black figure mask
            m[(img < 255) if img.ndim == 2 else (img[..., 3] > 0)] = 255
            sp = root / "frames" / f"seg_{i + 1:04d}.png"
            Image.fromarray(m).save(sp)
            segs.append(str(sp))
    pts2 = np.array([[[X0, ROW], [X1, ROW]]] * n_frames, float)
    seq = DrawnSequence(("l_elbow", "l_wrist"), pts2, (W, H), 24.0, tuple(images), {},
                        tuple(segs) if segmentation else ())
    drawing = root / "drawing.json"
    write_drawing(seq, drawing)

    sim = root / "sim"
    (sim / "render").mkdir(parents=True, exist_ok=True)
    P = np.array([[_world(X0, ROW, depths[0]), _world(X1, ROW, depths[1])]] * n_frames)
    vol = Volume("l_forearm", "l_elbow", "l_wrist", np.full((n_frames, 2), 0.03), ("box",) * n_frames)
    proxy = Proxy(("l_elbow", "l_wrist"), 24.0, (W, H), _camera().frames(n_frames), P,
                  np.zeros((n_frames, 2), bool), np.zeros(n_frames, int), (vol,))
    write_proxy(proxy, sim / "proxy.json", prior_file="prior.bvh", view={"azimuth": 0.0, "elevation": 0.0})
    renders = renders if renders is not None else [plane_render() for _ in range(n_frames)]
    frames = []
    for i, (beauty, depth, mask) in enumerate(renders):
        b, d, m = (sim / "render" / f"{kind}_{i + 1:04d}.{ext}" for kind, ext in
                   (("beauty", "png"), ("depth", "exr"), ("mask", "png")))
        Image.fromarray(beauty, "RGBA").save(b)
        write_depth_exr(d, depth)
        Image.fromarray(mask, "L").save(m)
        frames.append(SimFrame(i, str(b), str(d), str(m)))
    run = SimRun((W, H), 24.0, "m", str(sim / "proxy.json"), tuple(frames), recipe="test", scene=None,
                 render={"seconds": 0.1})
    write_sim(run, sim / "sim.json")
    return drawing, sim


def read_rgb(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        assert im.mode == "RGB"
        return np.asarray(im)


def edit_sim(sim: Path, **changes) -> None:
    doc = json.loads((sim / "sim.json").read_text())
    doc.update(changes)
    (sim / "sim.json").write_text(json.dumps(doc))


# ---------------------------------------------------------------- depth order (the test)

def test_depth_order_line_art(tmp_path):
    drawing, sim = make_scene(tmp_path)
    res = run_composite(drawing, sim, tmp_path / "out", video="none")
    out = read_rgb(res.images[0])

    # What the formula must give. Line art is black ink over white paper: α = (255 − g)/255, Υʰ = 0.
    g = line_drawing().astype(np.float64) / 255
    figure = (line_drawing() <= 229)  # α >= 0.1: the line and its soft rows, all inside the window
    plane = np.zeros((H, W), bool)
    plane[PLANE_ROWS] = True
    near = plane.copy()
    near[:, SPLIT:] = False
    behind_paper = np.where(plane[..., None], RED / 255.0, 1.0)          # C: the plane over white paper
    expected = np.where((figure & near)[..., None], RED / 255.0,        # drawing behind: only the plane
                        g[..., None] * behind_paper)                    # drawing in front: ink over C
    np.testing.assert_array_equal(out, to_uint8(expected))

    # The drawn line: hidden under the near half, visible (black) over the far half.
    assert tuple(out[ROW, 20]) == (255, 0, 0)
    assert tuple(out[ROW, 44]) == (0, 0, 0)
    assert tuple(out[ROW - 2, 44]) == (128, 0, 0)   # its soft edge is half ink over red
    assert tuple(out[ROW - 2, 20]) == (255, 0, 0)
    assert tuple(out[ROW, 5]) == (255, 0, 0)        # plane only
    assert tuple(out[5, 44]) == (255, 255, 255)     # paper only
    assert tuple(out[PLANE_ROWS.stop + 1, 5]) == (255, 255, 255)
    assert res.behind_pixels == (int((figure & near).sum()),)
    assert res.eta_sources == ("threshold",)

    doc = json.loads((tmp_path / "out" / "composite.json").read_text())
    assert doc["frames"][0]["eta_source"] == "threshold"
    assert doc["frames"][0]["behind_pixels"] == int((figure & near).sum())
    assert doc["frames"][0]["limbs"] == ["l_forearm"]
    assert doc["seconds_per_frame"] > 0


def test_depth_order_flips_with_the_plane(tmp_path):
    """Swap near and far halves: now the line shows on the left and hides on the right."""
    drawing, sim = make_scene(tmp_path, renders=[plane_render(near_left=False)])
    out = read_rgb(run_composite(drawing, sim, tmp_path / "out", video="none").images[0])
    assert tuple(out[ROW, 20]) == (0, 0, 0)
    assert tuple(out[ROW, 44]) == (255, 0, 0)


def test_depth_order_filled_with_own_alpha_and_segmentation(tmp_path):
    drawing, sim = make_scene(tmp_path, style="alpha", segmentation=True)
    res = run_composite(drawing, sim, tmp_path / "out", video="none")
    assert res.eta_sources == ("segmentation",)
    out = read_rgb(res.images[0])
    rgba = filled_drawing().astype(np.float64) / 255
    a = rgba[..., 3:]
    figure = rgba[..., 3] > 0
    plane = np.zeros((H, W), bool)
    plane[PLANE_ROWS] = True
    near = plane.copy()
    near[:, SPLIT:] = False
    C = np.where(plane[..., None], RED / 255.0, 1.0)
    expected = np.where((figure & near)[..., None], C, a * rgba[..., :3] + (1 - a) * C)
    np.testing.assert_array_equal(out, to_uint8(expected))
    assert tuple(out[ROW, 20]) == (255, 0, 0)      # the blue limb behind the near half
    assert tuple(out[ROW, 44]) == (0, 0, 255)      # in front of the far half
    assert tuple(out[ROW - 4, 44]) == (127, 0, 128)  # its half-transparent edge over red


def test_translucent_element_in_front_lets_the_drawing_show_through():
    beauty, depth, mask = plane_render(alpha=128)
    segs, deps = np.array([[[X0, ROW], [X1, ROW]]], float), np.array([[Z_ARM, Z_ARM]])
    res = composite(line_drawing(), segs, deps, beauty, depth, eta_r=mask, half_widths=np.array([[5.0, 5.0]]))
    a = 128 / 255
    assert tuple(res.image[ROW, 20]) == tuple(to_uint8(np.array([a * 1.0, 0, 0])))  # red half over black ink
    assert res.behind[ROW, 20] and not res.behind[ROW, 44]
    # in front of the far half: the ink over (half red over white paper)
    assert tuple(res.image[ROW - 2, 44]) == tuple(to_uint8(128 / 255 * np.array([1.0, 1 - a, 1 - a])))


def test_occlusion_of_the_render_gates_the_depth_test():
    """A depth where the render is empty (a holdout proxy's depth) does not put the drawing behind."""
    beauty = np.zeros((H, W, 4), np.uint8)
    depth = np.full((H, W), 1.0, np.float32)  # nearer than the arm everywhere, but nothing visible
    segs, deps = np.array([[[X0, ROW], [X1, ROW]]], float), np.array([[Z_ARM, Z_ARM]])
    res = composite(line_drawing(), segs, deps, beauty, depth, half_widths=np.array([[5.0, 5.0]]))
    assert not res.behind.any()
    np.testing.assert_array_equal(res.image, np.repeat(line_drawing()[..., None], 3, axis=2))
    _, behind = depth_test(np.ones((H, W), np.float32), res.drawing.eta, res.drawing.depth, depth)
    assert behind.sum() == res.drawing.eta.sum() > 0  # without ηʳ it would have


def test_depth_units_scale_the_drawing(tmp_path):
    """In centimetres the plane (250 / 350) is still in front of / behind the arm (300 cm)."""
    beauty, depth, mask = plane_render()
    drawing, sim = make_scene(tmp_path, renders=[(beauty, depth * 100, mask)])
    edit_sim(sim, depth_units="cm")
    out = read_rgb(run_composite(drawing, sim, tmp_path / "out", video="none").images[0])
    assert tuple(out[ROW, 20]) == (255, 0, 0) and tuple(out[ROW, 44]) == (0, 0, 0)
    edit_sim(sim, depth_units="m")  # metres again: 250 and 350 m are both behind 3 m
    out = read_rgb(run_composite(drawing, sim, tmp_path / "out", video="none").images[0])
    assert tuple(out[ROW, 20]) == (0, 0, 0) and tuple(out[ROW, 44]) == (0, 0, 0)


# ---------------------------------------------------------------- identity

@pytest.mark.parametrize("style", ["line", "alpha"])
def test_nothing_rendered_gives_the_drawing(tmp_path, style):
    empty = (np.zeros((H, W, 4), np.uint8), np.full((H, W), np.inf, np.float32), np.zeros((H, W), np.uint8))
    drawing, sim = make_scene(tmp_path, style=style, renders=[empty])
    out = read_rgb(run_composite(drawing, sim, tmp_path / "out", video="none").images[0])
    if style == "line":
        expected = np.repeat(line_drawing()[..., None], 3, axis=2)
    else:
        d = filled_drawing().astype(np.float64)
        a = d[..., 3:] / 255
        expected = np.rint(a * d[..., :3] + (1 - a) * 255).astype(np.uint8)
    np.testing.assert_array_equal(out, expected)


def test_identity_on_random_colour_line_art():
    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, size=(H, W, 3), dtype=np.uint8)
    segs, deps = np.array([[[X0, ROW], [X1, ROW]]], float), np.array([[Z_ARM, Z_ARM]])
    beauty = np.zeros((H, W, 4), np.uint8)
    res = composite(img, segs, deps, beauty, np.full((H, W), np.inf, np.float32), half_widths=np.array([[9.0, 9.0]]))
    np.testing.assert_array_equal(res.image, img)
    layer = drawing_layer(img)
    np.testing.assert_allclose(layer.alpha, 1 - img.min(axis=2) / 255, atol=1e-6)


# ---------------------------------------------------------------- depth of the drawing

@pytest.mark.parametrize("path", ["threshold", "segmentation"])
def test_depth_interpolation_and_clamping(path):
    segs = np.array([[[10.0, 10.0], [50.0, 10.0]]])
    deps = np.array([[2.0, 4.0]])
    kw = (dict(figure=np.ones((20, 60), bool)) if path == "segmentation"
          else dict(alpha=np.ones((20, 60), np.float32), half_widths=np.array([[8.0, 8.0]])))
    dd = drawing_depth(segs, deps, (20, 60), **kw)
    assert dd.source == path
    assert abs(dd.depth[10, 20] - 2.5) < 1e-4    # 25 % along
    assert abs(dd.depth[13, 30] - 3.0) < 1e-4    # half-way, off the axis: the closest point's depth
    assert abs(dd.depth[10, 55] - 4.0) < 1e-4    # beyond the wrist end: clamps
    assert abs(dd.depth[10, 3] - 2.0) < 1e-4     # beyond the elbow end: clamps
    if path == "threshold":
        assert np.isinf(dd.depth[0, 30]) and not dd.eta[0, 30]   # 10 px off the axis: outside the window
        assert dd.eta[2, 30] and not dd.eta[10, 59]              # 8 px: inside; 9 px past the end: outside
    else:
        assert dd.eta.all()


def test_window_follows_the_projected_radius():
    from celproxy.compositing import limb_half_widths

    hw = limb_half_widths(np.array([[0.04, 0.02]]), np.array([[2.0, 4.0]]), 100.0)
    m, pad = COMPOSITE_SETTINGS.window_margin, COMPOSITE_SETTINGS.window_pad_px
    np.testing.assert_allclose(hw, [[2.0 * m + pad, 0.5 * m + pad]])


def test_nearest_limb_wins_and_ties_go_to_the_nearer_depth():
    segs = np.array([[[0.0, 10.0], [40.0, 10.0]],    # horizontal, far (5 m)
                     [[20.0, 0.0], [20.0, 30.0]]])   # vertical, near (2 m)
    deps = np.array([[5.0, 5.0], [2.0, 2.0]])
    kw = dict(alpha=np.ones((30, 41), np.float32), half_widths=np.full((2, 2), 6.0))
    dd = drawing_depth(segs, deps, (30, 41), **kw)
    assert dd.depth[10, 5] == 5.0 and dd.limb[10, 5] == 0     # only near the horizontal one
    assert dd.depth[10, 20] == 2.0                             # on both: the nearer in depth
    assert dd.depth[11, 17] == 5.0 and dd.limb[11, 17] == 0    # 1 px from the far limb, 3 px from the near
    assert dd.depth[10, 18] == 5.0                             # 0 px against 2 px: the nearer in 2D
    assert dd.depth[10, 19] == 2.0 and dd.limb[10, 19] == 1    # 0 px against 1 px: a tie, the nearer depth
    assert dd.depth[11, 19] == 2.0                             # 1 px against 1 px: a tie
    rev = drawing_depth(segs[::-1], deps[::-1], (30, 41), **kw)
    np.testing.assert_array_equal(dd.depth, rev.depth)         # the rule does not depend on the order


def test_figure_from_segmentation_kinds():
    fig = np.zeros((H, W), bool)
    fig[10:20, 5:30] = True
    rgba = np.zeros((H, W, 4), np.uint8)
    rgba[fig] = (200, 30, 30, 255)
    on_white = np.full((H, W, 3), 255, np.uint8)
    on_white[fig] = (200, 30, 30)
    on_white[12, 8] = (0, 0, 0)           # a black pixel inside a painted figure is still the figure
    mask = np.zeros((H, W), np.uint8)
    mask[fig] = 255
    for seg in (rgba, on_white, mask, 255 - mask):
        np.testing.assert_array_equal(figure_from_segmentation(seg), fig)


# ---------------------------------------------------------------- bad input

def test_missing_sim_folder_and_file(tmp_path):
    drawing, sim = make_scene(tmp_path)
    with pytest.raises(InputError, match="simulation folder does not exist") as e:
        run_composite(drawing, tmp_path / "nope", tmp_path / "out")
    assert e.value.source.endswith("nope")
    (sim / "sim.json").unlink()
    with pytest.raises(InputError, match="does not exist") as e:
        run_composite(drawing, sim, tmp_path / "out")
    assert e.value.source.endswith("sim.json")
    assert not (tmp_path / "out").exists()


def test_wrong_format(tmp_path):
    drawing, sim = make_scene(tmp_path)
    edit_sim(sim, format="celproxy.proxy")
    with pytest.raises(InputError, match='expected "format": "celproxy.sim"') as e:
        run_composite(drawing, sim, tmp_path / "out")
    assert e.value.field == "format" and e.value.source.endswith("sim.json")


def test_frame_beyond_the_drawing(tmp_path):
    drawing, sim = make_scene(tmp_path)
    doc = json.loads((sim / "sim.json").read_text())
    doc["frames"][0]["frame"] = 5
    (sim / "sim.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"frame index 5 is outside the drawing .* 1 frames") as e:
        run_composite(drawing, sim, tmp_path / "out")
    assert e.value.frame == 5 and e.value.field == "frames[0].frame"


def test_wrong_render_size(tmp_path):
    drawing, sim = make_scene(tmp_path)
    edit_sim(sim, image_size=[40, 24])  # not a uniform fraction of 64x48
    with pytest.raises(InputError, match=r"renders are 40x24 but the drawing .* is 64x48") as e:
        run_composite(drawing, sim, tmp_path / "out")
    assert e.value.field == "image_size"
    edit_sim(sim, image_size=[W, H])
    Image.fromarray(np.zeros((24, 32, 4), np.uint8), "RGBA").save(sim / "render" / "beauty_0001.png")
    with pytest.raises(InputError, match=r"beauty_0001.png is 32x24 but the renders are 64x48") as e:
        run_composite(drawing, sim, tmp_path / "out")
    assert e.value.frame == 0 and e.value.field == "frames[0].beauty"


def test_renders_at_a_fraction_of_the_size_are_upscaled(tmp_path):
    """simulate --resolution 50: half-size passes are brought to the drawing's size; away from the
    element's edges the composite equals the full-size one."""
    from celproxy.compositing.frames import is_uniform_downscale, upscale_passes

    assert is_uniform_downscale((32, 24), (64, 48)) and is_uniform_downscale((51, 38), (512, 384))
    assert not is_uniform_downscale((40, 24), (64, 48)) and not is_uniform_downscale((128, 96), (64, 48))
    drawing, sim = make_scene(tmp_path)
    full = np.asarray(Image.open(run_composite(drawing, sim, tmp_path / "full", video="none").images[0]))
    r = sim / "render"
    beauty = np.asarray(Image.open(r / "beauty_0001.png"))
    depth = read_depth_exr(r / "depth_0001.exr")
    mask = np.asarray(Image.open(r / "mask_0001.png"))
    # the same passes at half size (every other pixel: the test scene is piecewise constant)
    Image.fromarray(np.ascontiguousarray(beauty[::2, ::2]), "RGBA").save(r / "beauty_0001.png")
    Image.fromarray(np.ascontiguousarray(mask[::2, ::2]), "L").save(r / "mask_0001.png")
    write_depth_exr(r / "depth_0001.exr", np.ascontiguousarray(depth[::2, ::2]))
    edit_sim(sim, image_size=[W // 2, H // 2])
    half = np.asarray(Image.open(run_composite(drawing, sim, tmp_path / "half", video="none").images[0]))
    assert half.shape == full.shape
    b2, d2, m2 = upscale_passes(beauty[::2, ::2], depth[::2, ::2], mask[::2, ::2], (W, H))
    assert b2.shape == (H, W, 4) and d2.shape == (H, W) and m2.shape == (H, W)
    assert np.array_equal(np.isinf(d2[::2, ::2]), np.isinf(depth[::2, ::2]))
    edges = np.zeros((H, W), bool)  # pixels next to a change of the element's alpha or depth
    for a in (beauty[..., 3].astype(float), np.nan_to_num(depth, posinf=99.0)):
        g = (np.abs(np.diff(a, axis=0, prepend=a[:1])) > 0) | (np.abs(np.diff(a, axis=1, prepend=a[:, :1])) > 0)
        edges |= g
    from scipy.ndimage import binary_dilation

    far = ~binary_dilation(edges, iterations=2)
    assert far.mean() > 0.5
    assert np.abs(half[far].astype(int) - full[far].astype(int)).max() <= 2


def test_wrong_depth_map_size(tmp_path):
    drawing, sim = make_scene(tmp_path)
    write_depth_exr(sim / "render" / "depth_0001.exr", np.ones((24, 32), np.float32))
    with pytest.raises(InputError, match="depth map is 32x24, expected 64x48") as e:
        run_composite(drawing, sim, tmp_path / "out")
    assert e.value.frame == 0 and e.value.field == "frames[0].depth"
    assert e.value.source.endswith("depth_0001.exr")


@pytest.mark.parametrize("kind", ["beauty", "depth", "mask"])
def test_missing_render_file(tmp_path, kind):
    drawing, sim = make_scene(tmp_path)
    ext = "exr" if kind == "depth" else "png"
    (sim / "render" / f"{kind}_0001.{ext}").unlink()
    with pytest.raises(InputError, match=f"the {kind} file .*{kind}_0001.{ext} does not exist") as e:
        run_composite(drawing, sim, tmp_path / "out")
    assert e.value.frame == 0 and e.value.field == f"frames[0].{kind}" and e.value.source.endswith("sim.json")


def test_missing_drawing_image_and_frame_count(tmp_path):
    drawing, sim = make_scene(tmp_path)
    (tmp_path / "frames" / "0001.png").unlink()
    with pytest.raises(InputError, match="the image .*0001.png does not exist") as e:
        run_composite(drawing, sim, tmp_path / "out")
    assert e.value.frame == 0 and e.value.field == "image" and e.value.source.endswith("drawing.json")

    drawing2, sim2 = make_scene(tmp_path / "two", n_frames=2)
    doc = json.loads(drawing2.read_text())
    doc["frames"] = doc["frames"][:1]
    drawing2.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="the drawing has 1 frames but the proxy .* has 2"):
        run_composite(drawing2, sim2, tmp_path / "out")


def test_bad_frame_entries(tmp_path):
    drawing, sim = make_scene(tmp_path, n_frames=2, renders=[plane_render(), plane_render()])
    doc = json.loads((sim / "sim.json").read_text())
    doc["frames"][1]["frame"] = 0
    (sim / "sim.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="expected increasing frame indices") as e:
        read_sim(sim)
    assert e.value.field == "frames[1].frame"
    doc["frames"][1] = {"frame": 1, "beuty": "x.png", "depth": "d.exr"}
    (sim / "sim.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="unknown field.*beuty") as e:
        read_sim(sim)
    doc["frames"][1] = {"frame": 1, "depth": "d.exr"}
    (sim / "sim.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="expected a path") as e:
        read_sim(sim)
    assert e.value.field == "frames[1].beauty" and e.value.frame == 1
    edit_sim(sim, depth_units="furlong")
    with pytest.raises(InputError, match="expected one of 'm', 'cm', 'mm'") as e:
        read_sim(sim)


def test_failure_leaves_no_output_and_foreign_folders_are_kept(tmp_path):
    drawing, sim = make_scene(tmp_path, n_frames=2, renders=[plane_render(), plane_render()])
    (sim / "render" / "beauty_0002.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="not a readable image") as e:
        run_composite(drawing, sim, tmp_path / "out", video="none")
    assert e.value.frame == 1
    assert not (tmp_path / "out").exists()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    with pytest.raises(InputError, match="was not written by celproxy"):
        run_composite(drawing, sim, mine)
    with pytest.raises(InputError, match="an input of this command"):
        run_composite(drawing, sim, sim)
    assert (mine / "notes.txt").read_text() == "keep me"


# ---------------------------------------------------------------- sim.json round trip

def test_sim_json_round_trip(tmp_path):
    drawing, sim = make_scene(tmp_path)
    run = read_sim(sim / "sim.json")
    doc = json.loads((sim / "sim.json").read_text())
    assert doc["frames"][0] == {"frame": 0, "beauty": "render/beauty_0001.png", "depth": "render/depth_0001.exr",
                                "mask": "render/mask_0001.png"}
    assert doc["proxy"] == "proxy.json" and doc["recipe"] == "test" and doc["render"] == {"seconds": 0.1}
    assert sim_to_dict(run, sim) == doc
    assert run.depth_scale == 1.0 and run.frame_indices == (0,)
    assert Path(run.frames[0].beauty) == sim / "render" / "beauty_0001.png"


# ---------------------------------------------------------------- video

def _three_frames(tmp_path):
    renders = [plane_render(split=s) for s in (16, 32, 48)]
    return make_scene(tmp_path, n_frames=3, renders=renders)


def test_video_mp4(tmp_path):
    import imageio_ffmpeg

    drawing, sim = _three_frames(tmp_path)
    res = run_composite(drawing, sim, tmp_path / "out", video="mp4")
    assert res.video_kind == "mp4" and res.video == tmp_path / "out" / "composite.mp4"
    assert res.video.read_bytes()[4:8] == b"ftyp"
    n, _ = imageio_ffmpeg.count_frames_and_secs(str(res.video))
    assert n == 3
    assert [p.name for p in res.images] == ["frame_0001.png", "frame_0002.png", "frame_0003.png"]
    # the frames differ where the plane's split moved
    a, b = read_rgb(res.images[0]), read_rgb(res.images[2])
    assert tuple(a[ROW, 40]) == (0, 0, 0) and tuple(b[ROW, 40]) == (255, 0, 0)


def test_video_gif_and_fallback(tmp_path, monkeypatch):
    drawing, sim = _three_frames(tmp_path)
    res = run_composite(drawing, sim, tmp_path / "out", video="gif")
    with Image.open(res.video) as im:
        assert im.format == "GIF" and im.n_frames == 3 and im.size == (W, H)
    import celproxy.io.video as video

    monkeypatch.setattr(video, "ffmpeg_available", lambda: None)
    res = run_composite(drawing, sim, tmp_path / "out", video="mp4")
    assert res.video_kind == "gif" and res.video.name == "composite.gif" and res.video.exists()
    assert any("mp4 not written" in n for n in res.notes)
    assert not (tmp_path / "out" / "composite.mp4").exists()


def test_subset_of_frames_and_odd_size_video(tmp_path):
    """Only the rendered frames are composited; an odd-sized drawing still makes an mp4."""
    import imageio_ffmpeg

    from celproxy.io.video import write_video

    drawing, sim = make_scene(tmp_path, n_frames=3, renders=[plane_render()] * 3)
    doc = json.loads((sim / "sim.json").read_text())
    doc["frames"] = [doc["frames"][0], dict(doc["frames"][2])]
    (sim / "sim.json").write_text(json.dumps(doc))
    res = run_composite(drawing, sim, tmp_path / "out", video="none")
    assert res.frames == (0, 2) and [p.name for p in res.images] == ["frame_0001.png", "frame_0003.png"]
    assert res.video is None
    frames = [np.full((47, 63, 3), v, np.uint8) for v in (0, 128, 255)]
    p = write_video(frames, tmp_path / "odd.mp4", 24, "mp4")
    assert imageio_ffmpeg.count_frames_and_secs(str(p))[0] == 3


# ---------------------------------------------------------------- speed

def test_speed_at_512x384_with_a_whole_figure():
    """All 14 limbs, both paths, at 512 × 384: well under a second per frame."""
    rng = np.random.default_rng(1)
    w, h = 512, 384
    segs = np.stack([rng.uniform([100, 50], [400, 330], size=(len(LIMBS), 2)),
                     rng.uniform([100, 50], [400, 330], size=(len(LIMBS), 2))], axis=1)
    deps = rng.uniform(2.5, 3.5, size=(len(LIMBS), 2))
    img = np.full((h, w), 255, np.uint8)
    img[50:330:3, 100:400] = 0
    seg = np.zeros((h, w), np.uint8)
    seg[40:340, 90:410] = 255
    beauty = rng.integers(0, 256, size=(h, w, 4), dtype=np.uint8)
    depth = rng.uniform(2, 4, size=(h, w)).astype(np.float32)
    hw = np.full((len(LIMBS), 2), 12.0)
    for s in (None, seg):
        t0 = time.perf_counter()
        res = composite(img, segs, deps, beauty, depth, segmentation=s, half_widths=hw)
        assert time.perf_counter() - t0 < 1.0
        assert res.drawing.eta.any()


# ---------------------------------------------------------------- photographed paper

def test_gray_paper_photographed_as_opaque_rgba():
    """A drawing photographed on gray paper and saved as RGBA with an opaque alpha (as AnimatedDrawings
    saves its textures): the paper is not ink, so the element shows over it, lit like the paper, and
    where nothing is added the drawing comes through exactly."""
    paper = np.array([150, 145, 140], np.uint8)
    rng = np.random.default_rng(3)
    img = np.empty((H, W, 4), np.uint8)
    img[..., :3] = np.clip(paper.astype(int) + rng.integers(-3, 4, size=(H, W, 3)), 0, 255)
    img[..., 3] = 255
    img[ROW - 1:ROW + 2, X0:X1 + 1, :3] = (40, 40, 120)  # the arm, in blue ink
    segs, deps = np.array([[[X0, ROW], [X1, ROW]]], float), np.array([[Z_ARM, Z_ARM]])
    beauty = np.zeros((H, W, 4), np.uint8)
    beauty[PLANE_ROWS, :SPLIT] = (*RED, 255)
    depth_r = np.full((H, W), np.inf, np.float32)
    depth_r[PLANE_ROWS, :SPLIT] = 2.5
    layer = drawing_layer(img)
    assert not layer.has_alpha and layer.alpha[2, 2] < 0.05  # the paper is not ink
    res = composite(img, segs, deps, beauty, depth_r, half_widths=np.array([[9.0, 9.0]]))
    out = res.image.astype(int)
    np.testing.assert_array_equal(out[:, SPLIT:], img[:, SPLIT:, :3])  # nothing added: exactly the drawing
    np.testing.assert_array_equal(out[:8], img[:8, :, :3])
    over_paper = out[PLANE_ROWS.start + 2, 2]
    assert over_paper[0] >= 140 and over_paper[1] <= 3 and over_paper[2] <= 3, over_paper  # red, lit like paper


def test_white_border_keeps_white_paper():
    """Line art on white: the paper is white and the layer is the paper's formula unchanged."""
    img = np.full((H, W), 255, np.uint8)
    img[ROW, X0:X1] = 0
    layer = drawing_layer(img)
    assert np.array_equal(np.asarray(layer.paper), np.ones(3, np.float32))
    np.testing.assert_allclose(layer.alpha, 1 - img / 255, atol=1e-6)


def test_composite_refuses_another_shots_drawing(tmp_path, sample_dir):
    """The attachment points lie on the drawn markers (level 1 is exact in the image): a drawing whose
    markers lie elsewhere, however many frames it has and whatever its size, is not the one the proxy was
    solved from."""
    from dataclasses import replace

    from celproxy.commands.composite import _drawn_marker_offset
    from celproxy.commands.solve import run_solve
    from celproxy.io.drawing_json import read_drawing
    from celproxy.io.proxy_json import read_proxy

    run_solve(sample_dir / "drawing.json", sample_dir / "prior_walk_06_01.bvh", tmp_path / "s", levels=("points",))
    proxy = read_proxy(tmp_path / "s" / "proxy.json")
    drawing = read_drawing(sample_dir / "drawing.json")
    assert _drawn_marker_offset(drawing, proxy) < 1e-3
    other = replace(drawing, points=drawing.points + [25.0, -10.0])
    assert _drawn_marker_offset(other, proxy) > 20.0
