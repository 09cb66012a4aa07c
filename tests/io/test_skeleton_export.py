"""The skeleton exports, checked by readers that are not celproxy's own.

- the skinned glTF (``write_skeleton_glb``): the Khronos validator, then forward kinematics from the
  file's node TRS and animation samples, read back with pygltflib;
- the BVH (``write_bvh``) through Blender's own importer (``bpy``, in a subprocess), and through the
  independent ``bvh`` package (20tab) with forward kinematics done here with scipy.

Clips: CMU 12_01 (cgspeed rig, 38 joints) and CMU 07_03 on the CC_Base rig (141 joints) from
shared/data/mocap, 60 frames each, plus a small synthetic rig whose non-root joint has animated
translations.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from conftest import MOCAP, run_gltf_validator

if not os.environ.get("CI"):  # CI installs the exporters' dependencies: a missing one fails there
    pytest.importorskip("pygltflib")
    pytest.importorskip("bvh")
import bvh as bvh_20tab  # noqa: E402
import pygltflib  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from celproxy.blender import blender_available, run_bvh_import  # noqa: E402
from celproxy.core.motion import Motion  # noqa: E402
from celproxy.core.skeleton import Skeleton  # noqa: E402
from celproxy.io.bvh import write_bvh  # noqa: E402
from celproxy.io.gltf_skin import rest_world_positions, write_skeleton_glb  # noqa: E402

N_FRAMES = 60
CLIPS = {
    "cgspeed": "cmu-cgspeed/cmu_12_01_walk.bvh",
    "cc_base": "cmu-cc/cmu_07_03_walk.bvh",
}
GLTF_TOL = 1e-4  # metres
BVH_TOL = 1e-4  # metres (6 decimals of degrees and metres in the file)
BLENDER_TOL = 0.01  # metres


def synthetic_motion(F: int = 12) -> Motion:
    """Root → a (translations animated) → b → b_end, plus an end site under the root; 30 fps."""
    skel = Skeleton(
        ("root", "a", "b", "b_end", "root_end"),
        np.array([-1, 0, 1, 2, 0]),
        np.array([[0, 0, 0], [0.1, 0.3, 0.0], [0.0, 0.4, 0.05], [0.0, 0.2, 0.0], [0.0, -0.1, 0.0]], float),
        np.array([False, False, False, True, True]),
    )
    t = np.arange(F) / F
    rng = np.random.default_rng(7)
    rot = np.broadcast_to(np.eye(3), (F, 5, 3, 3)).copy()
    for j in range(3):
        rv = np.outer(np.sin(2 * np.pi * t + j), rng.normal(size=3)) * 0.8
        rot[:, j] = Rotation.from_rotvec(rv).as_matrix()
    jt = np.broadcast_to(skel.offsets, (F, 5, 3)).copy()
    jt[:, 1] += np.stack([0.05 * np.sin(2 * np.pi * t), 0.1 * t, np.zeros(F)], axis=-1)
    root = np.stack([0.5 * t, 0.9 + 0.02 * np.cos(2 * np.pi * t), -0.2 * t], axis=-1)
    return Motion(30.0, skel, root, rot, jt)


@pytest.fixture(scope="module", params=[*CLIPS, "synthetic"])
def motion(request) -> Motion:
    if request.param == "synthetic":
        return synthetic_motion()
    path = MOCAP / CLIPS[request.param]
    if not path.exists():
        pytest.skip(f"mocap clip not found: {path}")
    from celproxy.io.mocap import read_clip

    return read_clip(path).motion.slice(0, N_FRAMES)


# --------------------------------------------------------------------------------------- glTF




_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_DTYPES = {pygltflib.FLOAT: np.float32, pygltflib.UNSIGNED_SHORT: np.uint16, pygltflib.UNSIGNED_INT: np.uint32, pygltflib.UNSIGNED_BYTE: np.uint8}


def _accessor(g: pygltflib.GLTF2, i: int) -> np.ndarray:
    acc = g.accessors[i]
    view = g.bufferViews[acc.bufferView]
    assert view.byteStride in (None, 0)
    n = _COMPONENTS[acc.type]
    dtype = np.dtype(_DTYPES[acc.componentType])
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    a = np.frombuffer(g.binary_blob(), dtype=dtype, count=acc.count * n, offset=start)
    return a.reshape(acc.count, n) if n > 1 else a


def _trs(t, r, s) -> np.ndarray:
    M = np.eye(4)
    M[:3, :3] = Rotation.from_quat(r).as_matrix() * np.asarray(s)[None, :]
    M[:3, 3] = t
    return M


class _Glb:
    def __init__(self, path: Path) -> None:
        self.g = pygltflib.GLTF2.load(str(path))
        g = self.g
        self.parent = {c: i for i, n in enumerate(g.nodes) for c in (n.children or [])}
        (self.anim,) = g.animations
        self.tracks: dict[tuple[int, str], tuple[np.ndarray, np.ndarray]] = {}
        for ch in self.anim.channels:
            s = self.anim.samplers[ch.sampler]
            assert s.interpolation == "LINEAR"
            self.tracks[(ch.target.node, ch.target.path)] = (_accessor(g, s.input), _accessor(g, s.output))

    def static(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self.g.nodes[i]
        assert n.matrix is None
        t = np.array(n.translation if n.translation is not None else [0, 0, 0], float)
        r = np.array(n.rotation if n.rotation is not None else [0, 0, 0, 1], float)
        s = np.array(n.scale if n.scale is not None else [1, 1, 1], float)
        return t, r, s

    def world(self, frame: int | None) -> np.ndarray:
        """(N, 4, 4) world matrices of every node at keyframe ``frame`` (None: the static rest TRS)."""
        N = len(self.g.nodes)
        W = [None] * N

        def local(i):
            t, r, s = self.static(i)
            if frame is not None:
                if (i, "translation") in self.tracks:
                    t = self.tracks[(i, "translation")][1][frame].astype(float)
                if (i, "rotation") in self.tracks:
                    r = self.tracks[(i, "rotation")][1][frame].astype(float)
                assert (i, "scale") not in self.tracks
            return _trs(t, r, s)

        def get(i):
            if W[i] is None:
                L = local(i)
                W[i] = L if i not in self.parent else get(self.parent[i]) @ L
            return W[i]

        return np.stack([get(i) for i in range(N)])


@pytest.fixture(scope="module")
def glb(motion, tmp_path_factory) -> tuple[Path, _Glb]:
    path = tmp_path_factory.mktemp("skin") / "skeleton.glb"
    write_skeleton_glb(motion, path)
    return path, _Glb(path)


def test_glb_khronos_validator(glb):
    report = run_gltf_validator(glb[0])
    for m in report["messages"]:
        print(f"glTF validator {m['severity']} {m['code']} {m.get('pointer', '')}: {m['message']}")
    assert report["numErrors"] == 0
    assert report["numWarnings"] == 0


def test_glb_hierarchy_and_skin(glb, motion):
    _, r = glb
    g, skel = r.g, motion.skeleton
    J = skel.n_joints
    (skin,) = g.skins
    assert len(skin.joints) == J
    names = [g.nodes[i].name for i in skin.joints]
    assert names == list(skel.names)
    for k, i in enumerate(skin.joints):
        p = r.parent.get(i)
        if skel.parents[k] < 0:
            assert p is None and i in g.scenes[g.scene].nodes
        else:
            assert p == skin.joints[skel.parents[k]]
        t, q, s = r.static(i)
        assert np.allclose(t, skel.offsets[k]) and np.allclose(q, [0, 0, 0, 1]) and np.allclose(s, 1)
    # the skinned mesh: a root of the scene, skin 0, no transform
    (mesh_node,) = [i for i, n in enumerate(g.nodes) if n.mesh is not None]
    n = g.nodes[mesh_node]
    assert n.skin == 0 and mesh_node in g.scenes[g.scene].nodes and mesh_node not in r.parent
    assert n.translation is None and n.rotation is None and n.scale is None and n.matrix is None
    prim = g.meshes[n.mesh].primitives[0]
    jnt = _accessor(g, prim.attributes.JOINTS_0)
    w = _accessor(g, prim.attributes.WEIGHTS_0)
    assert np.allclose(w.sum(axis=1), 1.0) and (jnt[:, 0] < J).all()
    # inverse bind matrices (column-major) × rest world = identity
    ibm = _accessor(g, skin.inverseBindMatrices).reshape(J, 4, 4).transpose(0, 2, 1)
    rest = r.world(None)[skin.joints]
    assert np.allclose(ibm @ rest, np.eye(4), atol=1e-5)
    assert np.allclose(rest[:, :3, 3], rest_world_positions(motion), atol=1e-6)
    # each bone's vertices, put at the rest pose, lie near its parent joint's rest position
    V = _accessor(g, prim.attributes.POSITION)
    d = np.linalg.norm(V - rest[jnt[:, 0], :3, 3], axis=1)
    assert d.max() < np.linalg.norm(skel.offsets, axis=1).max() + 0.05


def test_glb_animation_matches_forward_kinematics(glb, motion):
    _, r = glb
    skin = r.g.skins[0]
    F = motion.n_frames
    for (node, path), (times, values) in r.tracks.items():
        assert times.shape == (F,) and np.allclose(times, np.arange(F) / motion.fps, atol=1e-6)
        if path == "rotation":
            assert (np.einsum("fi,fi->f", values[1:], values[:-1]) >= 0).all(), "quaternion signs jump"
    expected = motion.joint_positions()
    worst = 0.0
    for f in sorted({0, 1, F // 3, F // 2, F - 1}):
        got = r.world(f)[skin.joints, :3, 3]
        worst = max(worst, float(np.abs(got - expected[f]).max()))
    print(f"glTF forward kinematics: max error {worst:.2e} m over {motion.skeleton.n_joints} joints")
    assert worst < GLTF_TOL


def test_glb_write_is_atomic(tmp_path):
    path = tmp_path / "s.glb"
    path.write_bytes(b"old")
    bad = synthetic_motion()
    rot = np.array(bad.rotations)
    rot[3, 1] = np.nan
    with pytest.raises(ValueError):
        write_skeleton_glb(Motion(bad.fps, bad.skeleton, bad.root_translation, rot, bad.joint_translations), path)
    assert path.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["s.glb"]


# --------------------------------------------------------------------------------------- BVH


@pytest.fixture(scope="module")
def bvh_file(motion, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bvh") / "s.bvh"
    write_bvh(motion, path)
    return path


def test_bvh_through_blender(bvh_file, motion):
    if not blender_available():
        if os.environ.get("CI"):
            pytest.fail("bpy (Blender as a Python module) is required in CI: pip install 'bpy==4.5.*'")
        pytest.skip("bpy (Blender as a Python module) is not installed: pip install 'bpy==4.5.*' to run this check")
    data = run_bvh_import(bvh_file)
    skel = motion.skeleton
    F = motion.n_frames
    assert data["frames"] == list(range(1, F + 1)), "Blender frame 1 + i should be BVH frame i"
    expected = motion.joint_positions()
    joints = [j for j in range(skel.n_joints) if not skel.end_sites[j]]
    assert set(data["bones"]) == {skel.names[j] for j in joints}
    got = np.stack([np.asarray(data["bones"][skel.names[j]]) for j in joints], axis=1)
    err = np.linalg.norm(got - expected[:, joints], axis=-1)
    # end sites: the tail of their parent's bone (Blender lengthens bones shorter than 1 mm)
    ends = [j for j in range(skel.n_joints) if skel.end_sites[j] and np.linalg.norm(skel.offsets[j]) > 2e-3]
    tails = np.asarray([data["tails"][skel.names[skel.parents[j]]] for j in ends]).reshape(len(ends), F, 3)
    end_err = np.linalg.norm(tails.transpose(1, 0, 2) - expected[:, ends], axis=-1)
    end_err = end_err if ends else np.zeros(1)  # CC_Base's end sites all have zero offsets
    print(
        f"Blender {data['blender_version']} BVH import: max head error {err.max():.2e} m "
        f"({len(joints)} bones × {F} frames), max end-site error {end_err.max():.2e} m ({len(ends)} end sites)"
    )
    assert err.max() < BLENDER_TOL
    assert end_err.max() < BLENDER_TOL


def _fk_20tab(path: Path) -> dict[str, np.ndarray]:
    """World positions (F, 3) of every joint and end site, from the ``bvh`` package's parse of ``path``."""
    mocap = bvh_20tab.Bvh(path.read_text())
    F = mocap.nframes
    pos: dict[str, np.ndarray] = {}
    ori: dict[str, np.ndarray] = {}

    def visit(node, parent: str | None) -> None:
        name = node.name
        offset = np.array([float(v) for v in node["OFFSET"]])
        channels = mocap.joint_channels(name)
        values = np.array(mocap.frames_joint_channels(name, channels), dtype=float).reshape(F, len(channels))
        local_t = np.broadcast_to(offset, (F, 3)).copy()
        pos_ch = [c for c in channels if c.endswith("position")]
        rot_ch = [c for c in channels if c.endswith("rotation")]
        if pos_ch:  # celproxy's writer: position channels replace OFFSET (the root's OFFSET is 0)
            assert len(pos_ch) == 3
            local_t = values[:, [channels.index(f"{a}position") for a in "XYZ"]]
            if parent is None:
                assert np.allclose(offset, 0)
        order = "".join(c[0].upper() for c in rot_ch)
        R = Rotation.from_euler(order, values[:, [channels.index(c) for c in rot_ch]], degrees=True).as_matrix()
        if parent is None:
            pos[name] = local_t
            ori[name] = R
        else:
            pos[name] = pos[parent] + np.einsum("fab,fb->fa", ori[parent], local_t)
            ori[name] = ori[parent] @ R
        for child in node.filter("JOINT"):
            visit(child, name)
        for end in node.filter("End"):
            eoff = np.array([float(v) for v in end["OFFSET"]])
            pos[f"{name}_end"] = pos[name] + ori[name] @ eoff

    visit(next(mocap.root.filter("ROOT")), None)
    return pos


def test_bvh_through_20tab_parser(bvh_file, motion):
    pos = _fk_20tab(bvh_file)
    skel = motion.skeleton
    assert set(pos) == set(skel.names)
    got = np.stack([pos[n] for n in skel.names], axis=1)
    err = np.abs(got - motion.joint_positions()).max()
    print(f"bvh (20tab) parse + scipy forward kinematics: max error {err:.2e} m")
    assert err < BVH_TOL
