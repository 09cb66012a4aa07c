"""Recognising a humanoid rig: which joint carries each canonical marker, by name and by structure.

:func:`match_rig` is celproxy's one rig matcher (``read_clip``, ``read_bvh``'s unit and up guess and
``celproxy info`` all go through it). It takes arrays (joint names, the ``parents`` array, rest
positions) and never reads a file. For each canonical marker (:data:`~celproxy.core.markers.MARKERS`)
it records *how* its joint was found:

``"profile"``
    A known family recognised by its own signature joints or namespace (CMU cgspeed MotionBuilder and
    3dsMax names, Reallusion CC_Base, AnimatedDrawings fair1, Rokoko, Mixamo): the profile's exact
    table (:data:`~celproxy.core.markers.PROFILES`).
``"name rule"``
    Any other humanoid naming. A name is normalised: a namespace (``mixamorig1:``, ``a|b``) and the
    prefixes ``DEF-``, ``Bip01 ``, ``CC_Base_`` are dropped, camelCase and the separators ``_ . -``
    and spaces split it into words, which are case-folded. A word ``l``/``left`` or ``r``/``right``
    gives the side, digits give a number, the other words joined give the body part, matched whole
    against synonyms (:data:`SIDED_PARTS`, :data:`CENTRAL_PARTS`, :data:`SPINE_PARTS`): HumanIK and
    MotionBuilder (``LeftArm``, ``LeftForeArm``, ``LeftUpLeg``, ``LeftLeg``, ``LeftToeBase``), Mixamo,
    Unity/Mecanim (``UpperArm_L``, ``LeftUpperArm``, ``LowerLeg``, ``Toes``), Unreal (``upperarm_l``,
    ``lowerarm_l``, ``thigh_r``, ``calf_l``, ``ball_l``, ``spine_01``), Blender Rigify
    (``DEF-upper_arm.L``, ``DEF-forearm.L``, ``DEF-shin.R``, ``DEF-toe.L``), 3ds Max Biped
    (``Bip01 L UpperArm``, ``Bip01 L Calf``, ``Bip01 L Toe0``), SMPL (``L_Shoulder`` is the upper arm,
    ``L_Collar`` the clavicle, ``L_Foot`` the toe), Reallusion CC. Because parts match whole,
    ``UpperArmTwist``, ``ForeArmRoll``, ``ToeBase_End`` or ``HeadTop_End`` never match. When several
    joints fit a marker, the better synonym wins, then the joint nearest the root (the main bone, not
    its ``.001`` segment); a part naming three or more joints of one side (``leg_l_1``, ``leg_l_2``,
    ...) names a limb, not a bone, and is not used. "shoulder" is the upper arm only on a rig without an "arm"/"upperarm"
    joint on that side (SMPL, CMU 3dsMax); "hand" is the wrist unless a "wrist" exists (SMPL), and
    "foot" the ankle unless an "ankle" exists (then it is the toe). The chest is the spine joint the
    arms hang from; the spine marker the spine joint nearest half-way from the pelvis to the chest.
``"structure"``
    Markers no name gives, placed from the skeleton (see below).
``"override"``
    Entries of a ``--markers-map`` file; they replace any other.

Marker semantics follow the CMU profile: a marker sits at a joint's position; ``l_shoulder`` is the
upper arm's root (not the clavicle), ``l_elbow`` the forearm's, ``l_wrist`` the hand's, ``l_hand`` a
finger base or the hand's end, ``l_hip`` the thigh's root, ``l_knee`` the shin's, ``l_ankle`` the
foot's, ``l_toe`` the toe.

Structure (:func:`body_structure`), from the rest pose, in any unit (lengths are fractions of the
skeleton's diameter, :class:`~celproxy.config.RigMatching`):

1. Each joint's longest path down the tree. A child branch is a *limb* branch when that path reaches
   ``limb_fraction`` of the diameter, a joint with two or more limb branches is a *hub*, and a limb
   branch with no hub below it is a *chain*; it is followed along its longest path (its main chain, so
   twist, roll, finger and end joints beside it do not matter) and needs ``min_chain_joints`` joints
   with a bone of their own (zero-length offsets are skipped).
2. Up is the opposite of the chains' summed hub-to-end directions (legs point down, arms cancel),
   snapped to an axis, unless given. A chain is a *leg* when it points down (``leg_max_angle_deg``) and
   ends near the lowest joint (``foot_band``), a *head* when it points up, otherwise an *arm*.
3. A humanoid has two legs and two arms. More than two of either (four legs, six arms) is refused.
4. On a leg, the hip, knee and ankle are the ends of its longest two bones in a row (the thigh and
   the shin; the bone from the hub, a pelvis bone, is left out), the toe the joint after them. On an
   arm, the wrist is the first joint where the fingers fork (else the end of the longest two bones
   after the clavicle), the elbow and shoulder the two joints before it, the hand the wrist's main
   child. Structure assumes no twist joint *on* a limb's main chain (a twist bone beside it is
   harmless); names cover rigs that split their bones (Rigify's ``.001`` segments). The
   pelvis is where the legs and the arms part, the chest the arms' hub, the neck the chest's child
   towards the head, the head the top of the neck's upward run (or its first fork: jaw, eyes).
5. Left and right are decided by geometry: the feet (ankle to toe, both agreeing, pointing away from
   the line through the hips by ``facing_min_angle_to_hips_deg``) give the facing, the character's
   left is up × facing, and a leg or arm is left when its root lies on that side of the other's. When
   the names say the opposite, the geometry wins and a *doubt* says so; when the feet give no facing
   the names decide (with no names, the character is taken to face +Z, also a doubt).

A rig whose names give every required marker is accepted even when the structure finds fewer limbs
than a humanoid has (a doubt says so); a rig with more is refused unless a markers map gives every
required marker.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..config import RIG_MATCHING, RigMatching
from ..errors import InputError
from .markers import MARKERS, REQUIRED_MARKERS, ResolvedProfile, best_profile, resolve_override

__all__ = [
    "RigMatch", "BodyStructure", "Limb", "JointName",
    "match_rig", "body_structure", "parse_joint_name", "rest_positions",
    "SIDED_PARTS", "CENTRAL_PARTS", "SPINE_PARTS",
]

# --------------------------------------------------------------------------------------------
# Name rules
# --------------------------------------------------------------------------------------------

_SIDE_WORDS = {"l": "l", "left": "l", "r": "r", "right": "r"}
_PREFIX = re.compile(r"^(?:def[-_.]|bip0*1(?:[ _]|$)|cc_base_|mixamorig\d*_)", re.IGNORECASE)

#: Per limb marker (without its ``l_``/``r_``): ``{part: rank}`` or ``{(part, number): rank}``
#: (lower rank is better; a number pins the joint's first number, e.g. ``Index1``).
SIDED_PARTS: dict[str, dict] = {
    "shoulder": {"upperarm": 0, "uparm": 0, "arm": 1, "shoulder": 2},
    "elbow": {"forearm": 0, "lowerarm": 0, "lowarm": 0, "elbow": 1},
    "wrist": {"wrist": 0, "hand": 1},
    "hand": {"fingerbase": 0, "handend": 0, "hand": 1,
             ("handmiddle", 1): 2, "middleproximal": 2, ("fmiddle", 1): 2, ("middle", 1): 2, ("mid", 1): 2,
             ("finger", 2): 2,
             ("handindex", 1): 3, "indexproximal": 3, ("findex", 1): 3, ("index", 1): 3, ("finger", 1): 3},
    "hip": {"upleg": 0, "upperleg": 0, "thigh": 0, "hip": 1},
    "knee": {"lowerleg": 0, "lowleg": 0, "calf": 0, "shin": 0, "leg": 1, "knee": 1},
    "ankle": {"ankle": 0, "foot": 1},
    "toe": {"toebase": 0, "toes": 0, "toe": 0, "ball": 0, "foot": 1},
}
#: Central markers other than the spine and chest: ``{part: rank}`` (names without a side).
CENTRAL_PARTS: dict[str, dict[str, int]] = {
    "pelvis": {"hips": 0, "pelvis": 0, "hip": 1},
    "neck": {"neck": 0, "lowerneck": 0, "neckbase": 0, "necktwist": 1, "upperneck": 2},
    "head": {"head": 0},
}
#: Parts naming a spine joint (the chest and spine markers are chosen among them).
SPINE_PARTS: frozenset[str] = frozenset({
    "spine", "chest", "upperchest", "lowerchest", "waist", "lowerback", "upperback", "back", "torso",
    "abdomen", "abdomenupper", "abdomenlower", "spinelower", "spinemid", "spineupper", "lowerspine",
    "midspine", "upperspine", "thorax",
})
_ARM = ("shoulder", "elbow", "wrist", "hand")
_LEG = ("hip", "knee", "ankle", "toe")


@dataclass(frozen=True)
class JointName:
    """A joint name split into what the name rules compare."""

    side: str | None  # "l", "r" or None
    part: str  # the words other than the side, joined: "upperarm"
    numbers: tuple[int, ...]


def parse_joint_name(name: str) -> JointName:
    """Split a joint name: ``"mixamorig:LeftForeArm"`` → (l, forearm), ``"DEF-spine.003"`` → (None,
    spine, 3), ``"Bip01 L Toe0"`` → (l, toe, 0), ``"UpperArm_L"`` → (l, upperarm)."""
    s = name.rsplit(":", 1)[-1].rsplit("|", 1)[-1].strip()
    for _ in range(3):
        t = _PREFIX.sub("", s)
        if t == s:
            break
        s = t
    s = re.sub(r"([a-z])([A-Z])", r"\1 \2", s)
    s = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1 \2", s)
    s = re.sub(r"([A-Za-z])(\d)", r"\1 \2", s)
    s = re.sub(r"(\d)([A-Za-z])", r"\1 \2", s)
    words = [w for w in re.split(r"[\s_.\-]+", s.lower()) if w]
    sides = {_SIDE_WORDS[w] for w in words if w in _SIDE_WORDS}
    numbers = tuple(int(w) for w in words if w.isdigit())
    part = "".join(w for w in words if w not in _SIDE_WORDS and not w.isdigit())
    return JointName(sides.pop() if len(sides) == 1 else None, part, numbers)


def _rank(table: Mapping, jn: JointName) -> int | None:
    best = None
    for key, r in table.items():
        if isinstance(key, tuple):
            ok = jn.part == key[0] and jn.numbers[:1] == (key[1],)
        else:
            ok = jn.part == key
        if ok and (best is None or r < best):
            best = r
    return best


# --------------------------------------------------------------------------------------------
# Structure
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Limb:
    """A limb chain found in the skeleton.

    ``hub`` is the joint it branches from, ``start`` its first joint, ``path`` its main chain (joint
    indices, ``start`` first), ``joints`` every joint of the branch; ``markers`` maps ``hip``,
    ``knee``, ... (or ``shoulder``, ...) to joints; ``side`` is ``"l"``, ``"r"`` or None (undecided).
    """

    kind: str  # "leg", "arm" or "head"
    hub: int
    start: int
    path: tuple[int, ...]
    joints: frozenset[int]
    markers: dict[str, int] = field(default_factory=dict)
    side: str | None = None


@dataclass(frozen=True)
class BodyStructure:
    """What :func:`body_structure` found.

    ``up`` (3,) is the unit up direction used (in the positions' frame), ``forward`` the facing from
    the feet (None when they give none), ``central`` maps pelvis/spine/chest/neck/head to joints.
    """

    up: np.ndarray
    legs: tuple[Limb, ...] = ()
    arms: tuple[Limb, ...] = ()
    heads: tuple[Limb, ...] = ()
    forward: np.ndarray | None = None
    central: dict[str, int] = field(default_factory=dict)

    @property
    def humanoid(self) -> bool:
        return len(self.legs) == 2 and len(self.arms) == 2

    @property
    def too_many(self) -> bool:
        return len(self.legs) > 2 or len(self.arms) > 2

    def summary(self, names: Sequence[str] | None = None) -> str:
        """``"2 leg chains (LHipJoint, RHipJoint), 2 arm chains (LeftShoulder, RightShoulder)"`` (head
        chains are named when there are some: a head is most often too short to be a chain)."""

        def part(limbs: tuple[Limb, ...], what: str) -> str:
            s = f"{len(limbs)} {what} chain" + ("" if len(limbs) == 1 else "s")
            if names is not None and limbs:
                s += " (" + ", ".join(names[l.start] for l in limbs) + ")"
            return s

        out = f"{part(self.legs, 'leg')}, {part(self.arms, 'arm')}"
        return out + (f" and {part(self.heads, 'head')}" if self.heads else "")


def rest_positions(parents: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(J, 3) float: joint positions of the rest pose (every rotation the identity), in the offsets' unit.

    parents : (J,) int, parents before children; offsets : (J, 3) float
    """
    parents = np.asarray(parents, dtype=np.int64)
    off = np.asarray(offsets, dtype=float)
    pos = np.zeros_like(off)
    pos[0] = off[0]
    for j in range(1, len(parents)):
        pos[j] = pos[parents[j]] + off[j]
    return pos


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def _cos(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    return float(a @ b / (na * nb)) if na > 0 and nb > 0 else -2.0


def _axis_name(v: np.ndarray) -> str:
    k = int(np.argmax(np.abs(v)))
    return ("+" if v[k] >= 0 else "-") + "xyz"[k]


def body_structure(
    parents: np.ndarray,
    positions: np.ndarray,
    end_sites: np.ndarray | None = None,
    *,
    up: np.ndarray | None = None,
    rules: RigMatching = RIG_MATCHING,
) -> BodyStructure:
    """Find the legs, arms, head and trunk of a skeleton from its rest pose (module docstring, steps 1-5).

    Parameters
    ----------
    parents : (J,) int
        Parent of each joint, -1 for the root; parents come before children.
    positions : (J, 3) float, any unit
        Rest-pose joint positions (:func:`rest_positions`).
    end_sites : (J,) bool, optional
        Joints that are BVH end sites (never given a marker).
    up : (3,) float, optional
        The up direction in the positions' frame; estimated from the limbs when not given.
    """
    par = np.asarray(parents, dtype=np.int64)
    P = np.asarray(positions, dtype=float)
    J = len(par)
    if P.shape != (J, 3):
        raise ValueError(f"positions must be (J, 3) with J={J}; got {P.shape}")
    end = np.zeros(J, dtype=bool) if end_sites is None else np.asarray(end_sites, dtype=bool)
    up0 = np.array([0.0, 1.0, 0.0]) if up is None else _unit(np.asarray(up, dtype=float))
    if J < 2:
        return BodyStructure(up0)
    children: list[list[int]] = [[] for _ in range(J)]
    for j in range(1, J):
        children[par[j]].append(j)
    seg = np.zeros((J, 3))
    seg[1:] = P[1:] - P[par[1:]]
    ell = np.linalg.norm(seg, axis=1)
    down = np.zeros(J)  # longest path from each joint down to a leaf
    main = np.full(J, -1)  # the child on that path
    top2 = np.zeros((J, 2))
    for j in range(J - 1, 0, -1):
        p, b = par[j], ell[j] + down[j]
        if b >= down[p]:
            down[p], main[p] = b, j
        if b > top2[p, 0]:
            top2[p] = (b, top2[p, 0])
        elif b > top2[p, 1]:
            top2[p, 1] = b
    diameter = float(max(top2.sum(axis=1).max(), down[0]))
    if not np.isfinite(diameter) or diameter <= 0:
        return BodyStructure(up0)
    coincident = ell <= rules.coincident_fraction * diameter
    coincident[0] = False
    limb_len = rules.limb_fraction * diameter
    major = [[c for c in children[j] if ell[c] + down[c] >= limb_len] for j in range(J)]
    hub = np.array([len(m) >= 2 for m in major])
    hub_below = hub.copy()
    for j in range(J - 1, 0, -1):
        hub_below[par[j]] |= hub_below[j]

    def main_path(j: int) -> list[int]:
        out = [j]
        while main[out[-1]] >= 0:
            out.append(int(main[out[-1]]))
        return out

    def subtree(j: int) -> frozenset[int]:
        out, stack = [], [j]
        while stack:
            k = stack.pop()
            out.append(k)
            stack.extend(children[k])
        return frozenset(out)

    def solid(path: Sequence[int]) -> list[int]:
        return [k for k in path if not coincident[k] and not end[k]]

    chains = []
    for h in np.flatnonzero(hub):
        for c in major[h]:
            if hub_below[c]:
                continue
            path = main_path(c)
            if len(solid(path)) >= rules.min_chain_joints:
                chains.append((int(h), int(c), path))
    if not chains:
        return BodyStructure(up0)
    if up is None:
        total = sum(P[path[-1]] - P[h] for h, _, path in chains)
        u = -_unit(np.asarray(total, dtype=float))
        if not np.any(u):
            u = up0
        k = int(np.argmax(np.abs(u)))
        if abs(u[k]) >= np.cos(np.radians(rules.up_snap_deg)):
            u = np.zeros(3)
            u[k] = np.sign(total[k]) * -1.0
        up_v = u
    else:
        up_v = up0
    height = P @ up_v
    lowest, tall = float(height.min()), float(np.ptp(height))
    cos_leg = np.cos(np.radians(rules.leg_max_angle_deg))
    cos_head = np.cos(np.radians(rules.head_max_angle_deg))
    legs, arms, heads = [], [], []
    for h, c, path in chains:
        v = P[path[-1]] - P[h]
        if _cos(v, -up_v) >= cos_leg and height[path[-1]] - lowest <= rules.foot_band * tall:
            kind = legs
        elif _cos(v, up_v) >= cos_head:
            kind = heads
        else:
            kind = arms
        kind.append((h, c, path))

    def longest_pair(pts: list[int]) -> int | None:
        """Index k such that pts[k] → pts[k+1] → pts[k+2] are the longest two bones in a row (the
        bone from the hub, a pelvis or clavicle bone, excluded)."""
        if len(pts) < 4:
            return None
        pair = [ell[pts[i]] + ell[pts[i + 1]] for i in range(2, len(pts) - 1)]
        return 1 + int(np.argmax(pair))

    def leg_markers(h: int, path: list[int]) -> dict[str, int]:
        pts = [h] + solid(path)
        k = longest_pair(pts)
        if k is None:
            return {}
        out = {"hip": pts[k], "knee": pts[k + 1], "ankle": pts[k + 2]}
        if k + 3 < len(pts):
            out["toe"] = pts[k + 3]
        return out

    cos_twist = np.cos(np.radians(rules.twist_max_angle_deg))

    def forks(j: int) -> bool:
        eff, stack = [], list(children[j])
        while stack:
            c = stack.pop()
            if coincident[c]:
                stack.extend(children[c])
            else:
                eff.append(c)
        if len(eff) < 2:
            return False
        m = max(eff, key=lambda c: ell[c] + down[c])
        return any(_cos(seg[c], seg[m]) < cos_twist for c in eff if c != m)

    def arm_markers(h: int, path: list[int]) -> dict[str, int]:
        pts = [h] + solid(path)
        if len(pts) < 4:
            return {}
        wrist = next((k for k in range(3, len(pts)) if forks(pts[k])), None)
        if wrist is None:  # no fingers fork (or the thumb lies along the hand): upper arm and forearm
            wrist = longest_pair(pts) + 2  # are the longest two bones after the clavicle
        out = {"shoulder": pts[wrist - 2], "elbow": pts[wrist - 1], "wrist": pts[wrist]}
        if main[pts[wrist]] >= 0:
            out["hand"] = int(main[pts[wrist]])
        return out

    leg_l = tuple(Limb("leg", h, c, tuple(p), subtree(c), leg_markers(h, p)) for h, c, p in legs)
    arm_l = tuple(Limb("arm", h, c, tuple(p), subtree(c), arm_markers(h, p)) for h, c, p in arms)
    head_l = tuple(Limb("head", h, c, tuple(p), subtree(c)) for h, c, p in heads)

    # the facing from the feet, then left and right
    forward = None
    if len(leg_l) == 2 and all("toe" in l.markers for l in leg_l):
        flat = lambda d: d - (d @ up_v) * up_v  # noqa: E731
        toes = [flat(P[l.markers["toe"]] - P[l.markers["ankle"]]) for l in leg_l]
        reach = sum(float(np.linalg.norm(P[l.markers["ankle"]] - P[l.markers["hip"]])) for l in leg_l)
        hips = flat(P[leg_l[0].markers["hip"]] - P[leg_l[1].markers["hip"]])
        f = toes[0] + toes[1]
        # the feet must agree, reach forward, and point away from the line through the hips
        if (reach > 0 and np.linalg.norm(f) >= rules.facing_min_fraction * reach
                and all(t @ f > 0 for t in toes)
                and abs(_cos(f, hips)) <= np.cos(np.radians(rules.facing_min_angle_to_hips_deg))):
            forward = _unit(f)
    if forward is not None:
        left = np.cross(up_v, forward)
        sided = []
        for group, key in ((leg_l, "hip"), (arm_l, "shoulder")):
            if len(group) == 2 and all(key in g.markers for g in group):
                a, b = group
                s = float((P[a.markers[key]] - P[b.markers[key]]) @ left)
                if abs(s) > rules.coincident_fraction * diameter:
                    a = Limb(a.kind, a.hub, a.start, a.path, a.joints, a.markers, "l" if s > 0 else "r")
                    b = Limb(b.kind, b.hub, b.start, b.path, b.joints, b.markers, "r" if s > 0 else "l")
                    group = (a, b)
            sided.append(group)
        leg_l, arm_l = sided

    central: dict[str, int] = {}
    if len(leg_l) == 2 and len(arm_l) == 2:

        def ancestors(j: int) -> list[int]:
            out = [j]
            while par[out[-1]] >= 0:
                out.append(int(par[out[-1]]))
            return out

        def lca(js: Sequence[int]) -> int:
            common = set(ancestors(js[0]))
            for j in js[1:]:
                common &= set(ancestors(j))
            return max(common, key=lambda k: len(ancestors(k)))

        chest = lca([a.start for a in arm_l])
        pelvis = lca([l.start for l in leg_l] + [chest])
        central["pelvis"], central["chest"] = pelvis, chest
        trunk = ancestors(chest)
        if pelvis in trunk:
            between = trunk[1:trunk.index(pelvis)][::-1]  # pelvis → chest, both excluded
            tol = rules.coincident_fraction * diameter
            cand = [k for k in between
                    if np.linalg.norm(P[k] - P[pelvis]) > tol and np.linalg.norm(P[k] - P[chest]) > tol]
            if cand:
                along = {k: a for k, a in zip(between, np.cumsum([ell[k] for k in between]))}
                half = (along[between[-1]] + ell[chest]) / 2 if between else 0.0
                central["spine"] = min(cand, key=lambda k: abs(along[k] - half))
        arm_joints = set().union(*(a.joints for a in arm_l))
        up_kids = [c for c in children[chest] if c not in arm_joints]
        if up_kids:
            neck = max(up_kids, key=lambda c: max(height[k] for k in main_path(c)))
            if max(height[k] for k in main_path(neck)) > height[chest]:
                central["neck"] = neck
                cos_hb = np.cos(np.radians(rules.head_bone_max_angle_deg))
                head, prev = neck, neck
                for k in solid(main_path(neck))[0 if coincident[neck] else 1:]:
                    if k == neck:
                        continue
                    if _cos(P[k] - P[prev], up_v) < cos_hb:
                        break
                    head, prev = k, k
                    if forks(k):  # jaw, eyes and face bones branch off the head
                        break
                central["head"] = head
    return BodyStructure(up_v, leg_l, arm_l, head_l, forward, central)


# --------------------------------------------------------------------------------------------
# The matcher
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RigMatch(ResolvedProfile):
    """A rig matched onto the canonical markers (a :class:`~celproxy.core.markers.ResolvedProfile`).

    ``how[k]`` says how ``markers[k]`` was found (``"profile"``, ``"name rule"``, ``"structure"`` or
    ``"override"``); ``doubts`` lists what the checks found questionable; ``structure`` is what the
    skeleton showed, in words (empty when no structure was given).
    """

    how: tuple[str, ...] = ()
    doubts: tuple[str, ...] = ()
    structure: str = ""

    def how_of(self, marker: str) -> str:
        return self.how[self.markers.index(marker)]


_OTHER = {"l": "r", "r": "l"}


def _mirror(m: str) -> str:
    return ("r_" + m[2:]) if m.startswith("l_") else ("l_" + m[2:]) if m.startswith("r_") else m


def match_rig(
    joint_names: Sequence[str],
    parents: np.ndarray | None = None,
    rest_positions: np.ndarray | None = None,
    override: Mapping[str, str] | None = None,
    *,
    end_sites: np.ndarray | None = None,
    up: np.ndarray | None = None,
    source: str | None = None,
    rules: RigMatching = RIG_MATCHING,
) -> RigMatch:
    """Map a rig's joints onto the canonical markers: profiles, name rules, structure, the user's map.

    Parameters
    ----------
    joint_names : sequence of str, (J,)
    parents : (J,) int, optional
        Parent of each joint (-1 for the root), parents first. Without it (and ``rest_positions``) only
        names are used.
    rest_positions : (J, 3) or (K, J, 3) float, any unit, optional
        Joint positions of the rest pose (:func:`rest_positions`), or of K poses tried in order (the
        rest pose, then the first frame: some rigs, Rokoko's, have every rest offset along the bone's
        own x, so only a frame shows the figure). The first pose whose structure is a humanoid is used.
    override : mapping, optional
        ``{marker: joint name}`` (a ``--markers-map`` file): replaces any other mapping.
    end_sites : (J,) bool, optional
        BVH end sites (no marker is placed on one by structure).
    up : (3,) float, optional
        Up in the positions' frame, when known; otherwise estimated from the limbs.
    source : str, optional
        The file, for error messages.

    Raises
    ------
    InputError
        The skeleton has more than two legs or two arms (it names what it found); or the required
        markers (pelvis, neck, head, shoulders, elbows, wrists, hips, knees, ankles) cannot all be
        mapped (it lists the missing markers, the joints seen and what the structure found); or the
        override names a joint the rig does not have.
    """
    names = tuple(joint_names)
    J = len(names)
    have_tree = parents is not None and rest_positions is not None and J > 0
    par = np.asarray(parents, dtype=np.int64) if parents is not None else None
    depth = np.zeros(J, dtype=np.int64)
    if par is not None:
        for j in range(1, J):
            depth[j] = depth[par[j]] + 1

    def is_below(j: int, anc: int) -> bool:
        if par is None:
            return True
        while j >= 0:
            if j == anc:
                return True
            j = int(par[j])
        return False

    body, P = None, None
    if have_tree:
        poses = np.asarray(rest_positions, dtype=float)
        poses = poses[None] if poses.ndim == 2 else poses
        bodies = [body_structure(par, pose, end_sites, up=up, rules=rules) for pose in poses]
        k = next((i for i, b in enumerate(bodies) if b.humanoid), None)
        if k is None:  # refused only when every pose shows too many limbs
            k = next((i for i, b in enumerate(bodies) if not b.too_many), 0)
        body, P = bodies[k], poses[k]
    doubts: list[str] = []

    # 1. a known family, recognised by its own signature
    chosen: dict[str, int] = {}
    how: dict[str, str] = {}
    prof, mapped, signature = best_profile(names)
    if signature > 0 and all(m in mapped for m in REQUIRED_MARKERS):
        chosen.update(mapped)
        how.update({m: "profile" for m in mapped})
        label = prof.name
    else:
        label = ""

    # 2. name rules, for what no profile gave
    parsed = [parse_joint_name(n) for n in names]

    def pick(cands: list[tuple[int, int]], below: int | None = None, used: set[int] = frozenset()) -> int | None:
        pool = [(r, j) for r, j in cands if j not in used]
        if below is not None:
            under = [(r, j) for r, j in pool if j != below and is_below(j, below)]
            pool = under or pool
        if not pool:
            return None
        return min(pool, key=lambda rj: (rj[0], depth[rj[1]], rj[1]))[1]

    def central(m: str) -> list[tuple[int, int]]:
        return [(r, j) for j, jn in enumerate(parsed)
                if jn.side is None and (r := _rank(CENTRAL_PARTS[m], jn)) is not None]

    named: dict[str, int] = {}
    if (j := pick(central("pelvis"))) is not None:
        named["pelvis"] = j
    # a part that names three or more joints of one side (leg_l_1, leg_l_2, ...) names a limb, not a bone
    counts: dict[tuple[str | None, str], int] = {}
    for jn in parsed:
        counts[jn.side, jn.part] = counts.get((jn.side, jn.part), 0) + 1
    for side in "lr":
        for group in (_ARM, _LEG):
            prev, used = None, set()
            for part in group:
                cands = [(r, j) for j, jn in enumerate(parsed)
                         if jn.side == side and (r := _rank(SIDED_PARTS[part], jn)) is not None
                         and (counts[side, jn.part] < 3 or any(isinstance(k, tuple) and k[0] == jn.part
                                                               for k in SIDED_PARTS[part]))]
                j = pick(cands, prev, used)
                if j is not None:
                    named[f"{side}_{part}"] = j
                    used.add(j)
                    prev = j
    spine_like = [j for j, jn in enumerate(parsed) if jn.side is None and jn.part in SPINE_PARTS]
    chest = None
    if spine_like:
        hub = body.central.get("chest") if body is not None else None
        if hub in spine_like:
            chest = hub
        else:
            arms = [named[m] for m in ("l_shoulder", "r_shoulder") if m in named]
            above = [j for j in spine_like if all(is_below(a, j) for a in arms)] or spine_like
            chest = max(above, key=lambda j: (depth[j], j))
        named["chest"] = chest
        if (par is not None and "pelvis" not in chosen and "pelvis" in named
                and not (chest == named["pelvis"] or is_below(chest, named["pelvis"]))):
            # a joint named like a pelvis that carries only the legs (a CC rig without its prefix: Hip is
            # the root, Pelvis its child with the thighs): the pelvis is where the spine and the legs part
            k = named["pelvis"]
            while k >= 0 and not (chest == k or is_below(chest, k)):
                k = int(par[k])
            if k >= 0:
                doubts.append(f"{names[named['pelvis']]} carries the legs but not the spine; pelvis = {names[k]}, "
                              "where the spine and the legs part")
                named["pelvis"] = k
        pelvis = chosen.get("pelvis", named.get("pelvis"))
        if pelvis is None and body is not None:
            pelvis = body.central.get("pelvis")  # Rigify: the root is DEF-spine, no joint says pelvis
        between = [j for j in spine_like if j != chest and is_below(chest, j)
                   and (pelvis is None or (j != pelvis and is_below(j, pelvis)))]
        if between and P is not None and pelvis is not None:
            size = float(np.ptp(P, axis=0).max()) or 1.0
            tol = rules.coincident_fraction * size
            between = [j for j in between if np.linalg.norm(P[j] - P[pelvis]) > tol
                       and np.linalg.norm(P[j] - P[chest]) > tol]

            def along(j: int) -> float:
                total, k = 0.0, j
                while k != pelvis and k >= 0:
                    total += float(np.linalg.norm(P[k] - P[par[k]]))
                    k = int(par[k])
                return total

            if between:
                half = along(chest) / 2
                named["spine"] = min(between, key=lambda j: (abs(along(j) - half), j))
        elif between:
            named["spine"] = sorted(between, key=lambda j: depth[j])[len(between) // 2]
    for m in ("neck", "head"):  # the neck above the chest, the head above the neck
        if (j := pick(central(m), named.get("neck") if m == "head" else chest)) is not None:
            named[m] = j
    n_named = 0
    for m in MARKERS:
        if m not in chosen and m in named:
            chosen[m], how[m] = named[m], "name rule"
            n_named += 1

    # 3. structure: the humanoid check, left and right by geometry, then what is still missing
    user: dict[str, int] = {}
    if override:
        user = resolve_override(override, names, source)
    n_struct = 0
    if body is not None:
        found = body.summary(names)
        if body.too_many:
            if all(m in user for m in REQUIRED_MARKERS):
                doubts.append(f"not a humanoid by its structure: found {found}; used the markers map")
            else:
                raise InputError(
                    f"not a humanoid rig: found {found}; celproxy needs two legs and two arms "
                    "(a --markers-map file giving every required marker uses it anyway)",
                    source=source, field="joints",
                )
        elif not body.humanoid:
            doubts.append(f"the structure check found {found} (a humanoid has 2 legs and 2 arms); "
                          "the mapping rests on names alone")
        else:
            facing = None if body.forward is None else _axis_name(body.forward)
            for group, parts, what in ((body.legs, _LEG, "leg"), (body.arms, _ARM, "arm")):
                other = body.arms if what == "leg" else body.legs
                for m in [m for m in chosen if m[2:] in parts]:
                    if any(chosen[m] in limb.joints for limb in other):
                        doubts.append(f"{m} -> {names[chosen[m]]} lies on an {'arm' if what == 'leg' else 'leg'} chain")
                name_sides = []
                for limb in group:
                    sides = {m[0] for m in chosen if m[2:] in parts and chosen[m] in limb.joints}
                    name_sides.append(sides)
                geo = [limb.side for limb in group]
                if None in geo:
                    # no facing: the names decide; with none, the character faces +Z (a doubt)
                    if all(len(s) == 1 for s in name_sides) and name_sides[0] != name_sides[1]:
                        geo = [next(iter(s)) for s in name_sides]
                    else:
                        fwd = np.array([0.0, 0.0, 1.0]) if abs(body.up[2]) < 0.9 else np.array([0.0, -1.0, 0.0])
                        left = np.cross(body.up, fwd)
                        key = parts[0]
                        if all(key in limb.markers for limb in group):
                            s = float((P[group[0].markers[key]] - P[group[1].markers[key]]) @ left)
                            geo = ["l", "r"] if s >= 0 else ["r", "l"]
                            doubts.append(f"the feet give no facing: took the character to face {_axis_name(fwd)} "
                                          f"to tell its left {what} from its right")
                    group = tuple(Limb(l.kind, l.hub, l.start, l.path, l.joints, l.markers, g)
                                  for l, g in zip(group, geo))
                elif all(s == {_OTHER[g]} for s, g in zip(name_sides, geo)):
                    # both limbs named the other way round: the geometry wins
                    for limb, g in zip(group, geo):
                        joints = ", ".join(names[chosen[m]] for m in MARKERS if m[2:] in parts
                                           and m in chosen and chosen[m] in limb.joints and how.get(m) != "override")
                        doubts.append(f"the joints named as the {'left' if g == 'r' else 'right'} {what} ({joints}) "
                                      f"lie on the character's {'right' if g == 'r' else 'left'} (it faces {facing}); "
                                      f"used as its {'right' if g == 'r' else 'left'} {what}")
                    swapped = {}
                    for m in list(chosen):
                        if m[2:] in parts:
                            swapped[_mirror(m)] = (chosen[m], how[m])
                    for m in [m for m in chosen if m[2:] in parts]:
                        del chosen[m]
                        del how[m]
                    for m, (j, h) in swapped.items():
                        chosen[m], how[m] = j, h
                else:
                    for limb, g, s in zip(group, geo, name_sides):
                        wrong = sorted(m for m in chosen if m[2:] in parts and chosen[m] in limb.joints and m[0] != g)
                        if wrong:
                            doubts.append(
                                f"{', '.join(f'{m} -> {names[chosen[m]]}' for m in wrong)}: named "
                                f"{'left' if wrong[0][0] == 'l' else 'right'} but on the character's "
                                f"{'left' if g == 'l' else 'right'} (it faces {facing})")
                for limb in group:
                    if limb.side is None:
                        continue
                    for part, j in limb.markers.items():
                        m = f"{limb.side}_{part}"
                        if m not in chosen:
                            chosen[m], how[m] = j, "structure"
                            n_struct += 1
            for m, j in body.central.items():
                if m not in chosen:
                    chosen[m], how[m] = j, "structure"
                    n_struct += 1
    else:
        found = ""

    if user:
        for m, j in user.items():
            chosen[m], how[m] = j, "override"
    if not label:
        label = "name-rules" if n_named else ("structure" if n_struct else "none")
        if n_named and n_struct:
            label += "+structure"
    if user:
        label += "+map"
    req_missing = [m for m in REQUIRED_MARKERS if m not in chosen]
    if req_missing:
        raise InputError(
            "unknown rig: could not map markers " + ", ".join(req_missing)
            + "; joints seen: " + ", ".join(names)
            + (f"; its structure shows {found}" if found else "")
            + ". Give a --markers-map file ({marker: joint name}) for this rig.",
            source=source, field="joints",
        )
    markers = tuple(m for m in MARKERS if m in chosen)
    return RigMatch(
        label, markers, tuple(int(chosen[m]) for m in markers), tuple(m for m in MARKERS if m not in chosen),
        how=tuple(how[m] for m in markers), doubts=tuple(doubts), structure=found,
    )
