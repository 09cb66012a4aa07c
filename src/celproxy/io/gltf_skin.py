"""A motion's skeleton as an animated, skinned glTF 2.0 binary (.glb), written with pygltflib.

Units and axes: glTF's own — right-handed, Y up, metres, like celproxy's world — so nothing is
converted. Layout:

- one node per joint, **end sites included** (as leaf nodes without animation), named as the
  skeleton names them; the node hierarchy is ``skeleton.parents``. Rest TRS: translation = the
  joint's offset (the root's: ``offsets[0]``, 0 for files read by :func:`~celproxy.io.bvh.read_bvh`),
  rotation identity, scale 1. The root joint node is a root of the scene.
- ``skins[0]``: every joint node, in skeleton order (so joint index = skeleton index), with
  ``skeleton`` = the root joint and ``inverseBindMatrices`` = the inverse of each joint's rest world
  matrix (a pure translation: minus its rest world position).
- ``animations[0]``: for every joint that is not an end site, a LINEAR rotation track (quaternions
  x, y, z, w from ``motion.rotations``, signs chosen so that successive keys lie in one hemisphere);
  for the root, a LINEAR translation track (``motion.root_translation``); for other joints whose
  ``motion.joint_translations`` differ from their offsets, a translation track too. Frame i is
  keyframe i at i / fps seconds.
- a mesh so that a viewer shows a figure: a thin capped prism per bone (from each joint's parent to
  the joint, at rest; bones shorter than 1 mm are left out), every vertex weighted 1.0 to the
  bone's parent joint (JOINTS_0 unsigned short, WEIGHTS_0 float). Its node (``<name>_mesh``) is a
  root of the scene with ``skin: 0`` and no transform, as the glTF spec requires of skinned meshes.

``asset.extras`` holds {"generator": "celproxy", "fps", "n_frames", "joints"}; every joint node has
extras {"kind": "joint", "end_site": bool}.
"""

from __future__ import annotations

import os

import numpy as np
import pygltflib as gl
from scipy.spatial.transform import Rotation

from ..core.motion import Motion
from .atomic import atomic_write_bytes
from .gltf import _Builder
from .meshes import axis_rotations, continuous_quaternions, unit_cylinder

__all__ = ["write_skeleton_glb", "build_skeleton_gltf", "rest_world_positions", "BONE_SEGMENTS", "MIN_BONE_LENGTH"]

#: Sides of each bone's prism.
BONE_SEGMENTS = 6
#: Bones shorter than this (metres) get no prism.
MIN_BONE_LENGTH = 1e-3
#: Bone prism radius: this fraction of the bone's length, clamped to [BONE_RADIUS_MIN, BONE_RADIUS_MAX] metres.
BONE_RADIUS_FRACTION = 0.08
BONE_RADIUS_MIN, BONE_RADIUS_MAX = 0.004, 0.03


def rest_world_positions(motion: Motion) -> np.ndarray:
    """(J, 3) metres: every joint's world position in the rest pose (identity rotations, root at ``offsets[0]``)."""
    skel = motion.skeleton
    pos = np.zeros((skel.n_joints, 3))
    pos[0] = skel.offsets[0]
    for j in range(1, skel.n_joints):
        pos[j] = pos[skel.parents[j]] + skel.offsets[j]
    return pos


def _translated_joints(motion: Motion) -> list[int]:
    """Non-root, non-end-site joints whose per-frame translations differ from their rest offsets."""
    jt = motion.joint_translations
    if jt is None:
        return []
    skel = motion.skeleton
    varying = np.ptp(jt, axis=0).max(axis=1) > 1e-9
    varying |= np.abs(jt[0] - skel.offsets).max(axis=1) > 1e-9
    varying[0] = False
    return [int(j) for j in np.flatnonzero(varying & ~skel.end_sites)]


def _bone_mesh(motion: Motion, rest: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The figure at rest: (positions (V, 3), normals (V, 3), triangles (T, 3), joint of each vertex (V,))."""
    skel = motion.skeleton
    cyl = unit_cylinder(BONE_SEGMENTS)
    P, N, T, W = [], [], [], []
    base = 0
    for j in range(1, skel.n_joints):
        p = int(skel.parents[j])
        axis = rest[j] - rest[p]
        length = float(np.linalg.norm(axis))
        if length < MIN_BONE_LENGTH:
            continue
        r = float(np.clip(BONE_RADIUS_FRACTION * length, BONE_RADIUS_MIN, BONE_RADIUS_MAX))
        R = Rotation.from_quat(axis_rotations(axis[None])[0]).as_matrix()
        # Radial normals stay radial and cap normals stay axial under the (r, length, r) scale.
        P.append(rest[p] + (cyl.positions * [r, length, r]) @ R.T)
        N.append(cyl.normals @ R.T)
        T.append(cyl.triangles + base)
        W.append(np.full(cyl.positions.shape[0], p))
        base += cyl.positions.shape[0]
    if not P:  # no bone has a length: a small prism at the root so that something shows
        P.append(rest[0] + cyl.positions * [0.02, 0.02, 0.02] - [0.0, 0.01, 0.0])
        N.append(cyl.normals)
        T.append(cyl.triangles)
        W.append(np.zeros(cyl.positions.shape[0], dtype=np.int64))
    return np.concatenate(P), np.concatenate(N), np.concatenate(T), np.concatenate(W)


def _joints_accessor(b: _Builder, joints: np.ndarray) -> int:
    """A VEC4 unsigned-short JOINTS_0 accessor: (joint, 0, 0, 0) per vertex."""
    a = np.zeros((joints.shape[0], 4), dtype=np.uint16)
    a[:, 0] = joints
    acc = gl.Accessor(
        bufferView=b._view(np.ascontiguousarray(a).tobytes(), gl.ARRAY_BUFFER),
        componentType=gl.UNSIGNED_SHORT,
        count=int(a.shape[0]),
        type=gl.VEC4,
    )
    b.gltf.accessors.append(acc)
    return len(b.gltf.accessors) - 1


def build_skeleton_gltf(motion: Motion, *, name: str = "skeleton") -> gl.GLTF2:
    """The glTF document of ``motion``'s skeleton (its binary blob set), as :func:`write_skeleton_glb` saves it."""
    skel = motion.skeleton
    J, F = skel.n_joints, motion.n_frames
    if J > 65535:
        raise ValueError(f"glTF skeleton export: at most 65535 joints, got {J}")
    arrays = [skel.offsets, motion.root_translation, motion.rotations]
    if motion.joint_translations is not None:
        arrays.append(motion.joint_translations)
    if not all(np.isfinite(a).all() for a in arrays) or not np.isfinite(motion.fps):
        raise ValueError("glTF skeleton export: the motion has non-finite offsets, translations, rotations or fps")
    b = _Builder()
    g = b.gltf
    rest = rest_world_positions(motion)

    # joints: node index = skeleton index
    for j in range(J):
        g.nodes.append(
            gl.Node(
                name=skel.names[j],
                translation=[float(v) for v in skel.offsets[j]],
                extras={"kind": "joint", "end_site": bool(skel.end_sites[j])},
            )
        )
    for j in range(1, J):
        g.nodes[int(skel.parents[j])].children.append(j)

    # animation
    times = np.arange(F, dtype=float) / motion.fps
    time = b.floats(times, gl.SCALAR, bounds=True)
    samplers: list[gl.AnimationSampler] = []
    channels: list[gl.AnimationChannel] = []

    def animate(node: int, path: str, values: np.ndarray, kind: str) -> None:
        samplers.append(gl.AnimationSampler(input=time, output=b.floats(values, kind), interpolation="LINEAR"))
        channels.append(gl.AnimationChannel(sampler=len(samplers) - 1, target=gl.AnimationChannelTarget(node=node, path=path)))

    animate(0, "translation", motion.root_translation, gl.VEC3)
    for j in _translated_joints(motion):
        animate(j, "translation", motion.joint_translations[:, j], gl.VEC3)
    for j in range(J):
        if skel.end_sites[j]:
            continue
        q = continuous_quaternions(Rotation.from_matrix(motion.rotations[:, j]).as_quat())
        animate(j, "rotation", q, gl.VEC4)
    g.animations.append(gl.Animation(name=name, samplers=samplers, channels=channels))

    # skin: the inverse rest world matrices (column-major, as glTF stores MAT4)
    ibm = np.broadcast_to(np.eye(4), (J, 4, 4)).copy()
    ibm[:, :3, 3] = -rest
    ibm_acc = b.floats(np.transpose(ibm, (0, 2, 1)).reshape(J, 16), gl.MAT4)
    g.skins.append(gl.Skin(name=name, inverseBindMatrices=ibm_acc, joints=list(range(J)), skeleton=0))

    # the figure
    pos, nrm, tri, joint_of = _bone_mesh(motion, rest)
    V = pos.shape[0]
    weights = np.zeros((V, 4))
    weights[:, 0] = 1.0
    prim = gl.Primitive(
        attributes=gl.Attributes(
            POSITION=b.floats(pos, gl.VEC3, target=gl.ARRAY_BUFFER, bounds=True),
            NORMAL=b.floats(nrm, gl.VEC3, target=gl.ARRAY_BUFFER),
            JOINTS_0=_joints_accessor(b, joint_of),
            WEIGHTS_0=b.floats(weights, gl.VEC4, target=gl.ARRAY_BUFFER),
        ),
        indices=b.indices(tri, V),
        material=b.material("bone", (0.8, 0.8, 0.75, 1.0)),
        mode=gl.TRIANGLES,
    )
    g.meshes.append(gl.Mesh(name=f"{name}_bones", primitives=[prim]))
    mesh_node = b.node(gl.Node(name=f"{name}_mesh", mesh=0, skin=0, extras={"kind": "skinned_mesh"}))

    g.scenes.append(gl.Scene(name=name, nodes=[0, mesh_node]))
    g.scene = 0
    g.asset.extras = {"generator": "celproxy", "fps": float(motion.fps), "n_frames": F, "joints": list(skel.names)}
    g.buffers.append(gl.Buffer(byteLength=len(b.blob)))
    g.set_binary_blob(bytes(b.blob))
    return g


def write_skeleton_glb(motion: Motion, path: str | os.PathLike, *, name: str = "skeleton") -> None:
    """Write ``motion``'s skeleton and animation to ``path`` as a skinned binary glTF (.glb), atomically.

    See the module docstring for the layout. Raises ValueError for a motion glTF cannot hold
    (non-finite values, more than 65535 joints); nothing is written then.
    """
    g = build_skeleton_gltf(motion, name=name)
    atomic_write_bytes(path, b"".join(g.save_to_bytes()))
