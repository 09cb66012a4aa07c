"""Canonical virtual markers, their hierarchy, limbs and chains, and rig marker profiles.

The canonical markers are the points celproxy reasons about, whatever the rig or the drawing tool
(paper §3.1: "virtual markers"). A motion-capture rig is mapped onto them by a :class:`MarkerProfile`;
a drawing annotates any subset of them.

Definitions (on a motion-capture rig):

- ``pelvis``: the hip/root joint; ``spine``: a mid-back joint; ``chest``: the top of the spine, where
  the clavicles attach; ``neck``: the base of the neck (the first neck joint above the spine);
  ``head``: the head joint.
- ``shoulder``: the upper-arm joint; ``elbow``: the forearm joint; ``wrist``: the hand joint;
  ``hand``: the base of the fingers (or the hand's end).
- ``hip``: the thigh joint; ``knee``: the shin joint; ``ankle``: the foot joint; ``toe``: the toe base.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .units import CHAIN_OF_STATURE

__all__ = [
    "MARKERS",
    "MARKER_PARENT",
    "LIMBS",
    "CHAINS",
    "UPPER_BODY_CHAINS",
    "LOWER_BODY_CHAINS",
    "UPPER_BODY",
    "LOWER_BODY",
    "FOOT_MARKERS",
    "figure_chain",
    "figure_height",
    "Limb",
    "MarkerProfile",
    "PROFILES",
    "marker_index",
    "check_marker_names",
    "subset_parents",
    "mirror_name", "resolve_override",
    "detect_profile",
    "best_profile",
    "profile_from_mapping",
    "ResolvedProfile",
    "REQUIRED_MARKERS",
]

#: The canonical virtual markers, in their canonical order.
MARKERS: tuple[str, ...] = (
    "pelvis", "spine", "chest", "neck", "head",
    "l_shoulder", "l_elbow", "l_wrist", "l_hand",
    "r_shoulder", "r_elbow", "r_wrist", "r_hand",
    "l_hip", "l_knee", "l_ankle", "l_toe",
    "r_hip", "r_knee", "r_ankle", "r_toe",
)

#: Parent of each canonical marker in the marker hierarchy (walked out from the pelvis).
MARKER_PARENT: dict[str, str | None] = {
    "pelvis": None, "spine": "pelvis", "chest": "spine", "neck": "chest", "head": "neck",
    "l_shoulder": "neck", "l_elbow": "l_shoulder", "l_wrist": "l_elbow", "l_hand": "l_wrist",
    "r_shoulder": "neck", "r_elbow": "r_shoulder", "r_wrist": "r_elbow", "r_hand": "r_wrist",
    "l_hip": "pelvis", "l_knee": "l_hip", "l_ankle": "l_knee", "l_toe": "l_ankle",
    "r_hip": "pelvis", "r_knee": "r_hip", "r_ankle": "r_knee", "r_toe": "r_ankle",
}


@dataclass(frozen=True)
class Limb:
    """A rigid body segment between two markers (``start`` nearer the pelvis)."""

    name: str
    start: str
    end: str


#: The limbs that get collision volumes (paper §3.4.2) and bone-length constraints (§3.4.3).
LIMBS: tuple[Limb, ...] = (
    Limb("torso", "pelvis", "neck"),
    Limb("neck", "neck", "head"),
    Limb("l_upper_arm", "l_shoulder", "l_elbow"),
    Limb("l_forearm", "l_elbow", "l_wrist"),
    Limb("l_hand", "l_wrist", "l_hand"),
    Limb("r_upper_arm", "r_shoulder", "r_elbow"),
    Limb("r_forearm", "r_elbow", "r_wrist"),
    Limb("r_hand", "r_wrist", "r_hand"),
    Limb("l_thigh", "l_hip", "l_knee"),
    Limb("l_shin", "l_knee", "l_ankle"),
    Limb("l_foot", "l_ankle", "l_toe"),
    Limb("r_thigh", "r_hip", "r_knee"),
    Limb("r_shin", "r_knee", "r_ankle"),
    Limb("r_foot", "r_ankle", "r_toe"),
)

#: Marker chains walked out from the pelvis (paper §3.2, the pose descriptor).
CHAINS: dict[str, tuple[str, ...]] = {
    "head": ("pelvis", "spine", "chest", "neck", "head"),
    "l_arm": ("neck", "l_shoulder", "l_elbow", "l_wrist", "l_hand"),
    "r_arm": ("neck", "r_shoulder", "r_elbow", "r_wrist", "r_hand"),
    "l_leg": ("pelvis", "l_hip", "l_knee", "l_ankle", "l_toe"),
    "r_leg": ("pelvis", "r_hip", "r_knee", "r_ankle", "r_toe"),
}
#: The chains retargeted to the drawing (both arms and the head).
UPPER_BODY_CHAINS: tuple[str, ...] = ("head", "l_arm", "r_arm")
#: The chains left as the prior's (both legs), to keep ground contact.
LOWER_BODY_CHAINS: tuple[str, ...] = ("l_leg", "r_leg")

UPPER_BODY: frozenset[str] = frozenset(
    m for c in UPPER_BODY_CHAINS for m in CHAINS[c][1:]
)
LOWER_BODY: frozenset[str] = frozenset(
    m for c in LOWER_BODY_CHAINS for m in CHAINS[c][1:]
)
#: the foot markers: what stands on the floor (planted feet, floor anchors, the floor shift)
FOOT_MARKERS: tuple[str, ...] = ("l_ankle", "r_ankle", "l_toe", "r_toe")


def marker_index(names: Sequence[str]) -> dict[str, int]:
    """Map marker name → column index for a marker list."""
    return {n: i for i, n in enumerate(names)}


def check_marker_names(names: Iterable[str], *, source: str | None = None, field: str = "markers") -> tuple[str, ...]:
    """Return ``names`` as a tuple after checking each is canonical and none repeats."""
    out = tuple(names)
    seen = set()
    for n in out:
        if n not in MARKER_PARENT:
            raise InputError(
                f"unknown marker name {n!r}; expected one of: {', '.join(MARKERS)}",
                source=source, field=field,
            )
        if n in seen:
            raise InputError(f"marker {n!r} is listed twice", source=source, field=field)
        seen.add(n)
    return out


def subset_parents(names: Sequence[str]) -> list[int]:
    """Parent index of each marker within a subset: its nearest ancestor that is in the subset.

    Returns
    -------
    parents : list of int
        ``parents[k]`` is the index in ``names`` of marker k's nearest present ancestor, or -1.
    """
    idx = marker_index(names)
    out = []
    for n in names:
        p = MARKER_PARENT[n]
        while p is not None and p not in idx:
            p = MARKER_PARENT[p]
        out.append(-1 if p is None else idx[p])
    return out


def mirror_name(name: str) -> str:
    """``l_wrist`` ↔ ``r_wrist``; central markers map to themselves."""
    if name.startswith("l_"):
        return "r_" + name[2:]
    if name.startswith("r_"):
        return "l_" + name[2:]
    return name


# --------------------------------------------------------------------------------------------
# Marker profiles
# --------------------------------------------------------------------------------------------


def _norm_joint(name: str) -> str:
    """Joint name as compared by profiles: namespace (``mixamorig:``) dropped, case folded."""
    return name.rsplit(":", 1)[-1].rsplit("|", 1)[-1].strip().lower()


@dataclass(frozen=True)
class MarkerProfile:
    """How one family of rigs maps its joints onto the canonical markers.

    ``joints[marker]`` lists candidate joint names; the first one the skeleton has is used.
    ``signature`` lists joint names that identify the family (used to break ties).
    """

    name: str
    description: str
    joints: Mapping[str, tuple[str, ...]]
    signature: tuple[str, ...] = ()
    namespace: str | None = None

    def resolve(self, joint_names: Sequence[str]) -> tuple[dict[str, int], list[str]]:
        """Map markers to joint indices for a skeleton.

        Returns
        -------
        mapped : dict
            marker name → joint index, for every marker this profile could map.
        missing : list of str
            canonical markers that could not be mapped.
        """
        lookup: dict[str, int] = {}
        for i, n in enumerate(joint_names):
            lookup.setdefault(_norm_joint(n), i)
        mapped: dict[str, int] = {}
        for m in MARKERS:
            for cand in self.joints.get(m, ()):
                j = lookup.get(_norm_joint(cand))
                if j is not None:
                    mapped[m] = j
                    break
        missing = [m for m in MARKERS if m not in mapped]
        return mapped, missing

    def matches_signature(self, joint_names: Sequence[str]) -> int:
        names = {_norm_joint(n) for n in joint_names}
        score = sum(_norm_joint(s) in names for s in self.signature)
        if self.namespace is not None:
            ns = self.namespace.lower()
            score += sum(n.lower().startswith(ns + ":") for n in joint_names[:1])
        return score


def _sided(left: Mapping[str, Sequence[str]], centre: Mapping[str, Sequence[str]]) -> dict[str, tuple[str, ...]]:
    """Build a profile's joint table from the left side, mirroring the names to the right."""
    out = {k: tuple(v) for k, v in centre.items()}
    for marker, cands in left.items():
        out["l_" + marker] = tuple(cands)
        rights = []
        for c in cands:
            r = re.sub(r"Left", "Right", c)
            r = re.sub(r"_L_", "_R_", r)
            r = re.sub(r"^L(?=[A-Z])", "R", r)
            r = re.sub(r"^l(?=[a-z])", "r", r) if r == c else r
            rights.append(r)
        out["r_" + marker] = tuple(rights)
    return out


PROFILES: tuple[MarkerProfile, ...] = (
    MarkerProfile(
        "cmu-motionbuilder",
        'CMU (cgspeed) "MotionBuilder-friendly" names: Hips, LowerBack, Spine, Spine1, Neck, Neck1, Head, LeftArm, ...',
        _sided(
            {"shoulder": ["LeftArm"], "elbow": ["LeftForeArm"], "wrist": ["LeftHand"],
             "hand": ["LeftFingerBase", "LeftHandIndex1"], "hip": ["LeftUpLeg"], "knee": ["LeftLeg"],
             "ankle": ["LeftFoot"], "toe": ["LeftToeBase"]},
            {"pelvis": ["Hips"], "spine": ["Spine"], "chest": ["Spine1"], "neck": ["Neck"], "head": ["Head"]},
        ),
        signature=("LowerBack", "Neck1", "LeftFingerBase", "LHipJoint"),
    ),
    MarkerProfile(
        "cmu-3dsmax",
        'CMU (cgspeed) "3dsMax-friendly" names: Hips, lowerback, Chest, Chest2, lowerneck, Neck, Head, LeftShoulder, ...',
        _sided(
            {"shoulder": ["LeftShoulder"], "elbow": ["LeftElbow"], "wrist": ["LeftWrist"],
             "hand": ["lhand", "LFingers"], "hip": ["LeftHip"], "knee": ["LeftKnee"],
             "ankle": ["LeftAnkle"], "toe": ["LeftToe"]},
            {"pelvis": ["Hips"], "spine": ["Chest"], "chest": ["Chest2"], "neck": ["lowerneck"], "head": ["Head"]},
        ),
        signature=("lowerback", "lowerneck", "LeftCollar", "Chest2"),
    ),
    MarkerProfile(
        "cc-base",
        "Reallusion Character Creator CC_Base rig (CC_Base_Hip, CC_Base_Spine01, CC_Base_L_Thigh, ...)",
        _sided(
            {"shoulder": ["CC_Base_L_Upperarm"], "elbow": ["CC_Base_L_Forearm"], "wrist": ["CC_Base_L_Hand"],
             "hand": ["CC_Base_L_Mid1", "CC_Base_L_Index1"], "hip": ["CC_Base_L_Thigh"],
             "knee": ["CC_Base_L_Calf"], "ankle": ["CC_Base_L_Foot"], "toe": ["CC_Base_L_ToeBase"]},
            {"pelvis": ["CC_Base_Hip"], "spine": ["CC_Base_Spine01"], "chest": ["CC_Base_Spine02"],
             "neck": ["CC_Base_NeckTwist01"], "head": ["CC_Base_Head"]},
        ),
        signature=("CC_Base_Hip", "CC_Base_Waist"),
    ),
    MarkerProfile(
        "animated-drawings-fair1",
        "AnimatedDrawings fair1 rig (Hips, Spine..Spine3, Neck, Head, LeftArm, LeftHandEnd, ...)",
        _sided(
            {"shoulder": ["LeftArm"], "elbow": ["LeftForeArm"], "wrist": ["LeftHand"],
             "hand": ["LeftHandEnd"], "hip": ["LeftUpLeg"], "knee": ["LeftLeg"],
             "ankle": ["LeftFoot"], "toe": ["LeftToeBase"]},
            {"pelvis": ["Hips"], "spine": ["Spine1"], "chest": ["Spine3"], "neck": ["Neck"], "head": ["Head"]},
        ),
        signature=("Spine3", "LeftHandEnd"),
    ),
    MarkerProfile(
        "rokoko",
        "Rokoko Studio rig (Hips, Spine, Spine1, Spine2, Neck, Head, LeftInHandIndex, ...)",
        _sided(
            {"shoulder": ["LeftArm"], "elbow": ["LeftForeArm"], "wrist": ["LeftHand"],
             "hand": ["LeftHandMiddle1", "LeftHandIndex1"], "hip": ["LeftUpLeg"], "knee": ["LeftLeg"],
             "ankle": ["LeftFoot"], "toe": ["LeftToeBase", "LeftToe"]},
            {"pelvis": ["Hips"], "spine": ["Spine1"], "chest": ["Spine2"], "neck": ["Neck"], "head": ["Head"]},
        ),
        signature=("LeftInHandIndex", "LeftInHandMiddle"),
    ),
    MarkerProfile(
        "mixamo",
        "Adobe Mixamo rig (mixamorig:Hips, mixamorig:Spine1, mixamorig:LeftArm, ...)",
        _sided(
            {"shoulder": ["LeftArm"], "elbow": ["LeftForeArm"], "wrist": ["LeftHand"],
             "hand": ["LeftHandMiddle1", "LeftHandIndex1"], "hip": ["LeftUpLeg"], "knee": ["LeftLeg"],
             "ankle": ["LeftFoot"], "toe": ["LeftToeBase"]},
            {"pelvis": ["Hips"], "spine": ["Spine1"], "chest": ["Spine2"], "neck": ["Neck"], "head": ["Head"]},
        ),
        namespace="mixamorig",
    ),
)

#: Markers a profile must map for a rig to count as that profile at all.
REQUIRED_MARKERS: tuple[str, ...] = (
    "pelvis", "neck", "head", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
    "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle",
)


@dataclass(frozen=True)
class ResolvedProfile:
    """A profile applied to one skeleton: which joint carries each canonical marker."""

    profile: str
    markers: tuple[str, ...]
    joints: tuple[int, ...]
    missing: tuple[str, ...] = field(default=())

    def joint_of(self, marker: str) -> int:
        return self.joints[self.markers.index(marker)]


def profile_from_mapping(mapping: Mapping[str, str], *, name: str = "custom") -> MarkerProfile:
    """A profile from a plain ``{marker: joint name}`` mapping (the ``--markers-map`` file)."""
    check_marker_names(mapping.keys(), field="markers-map")
    return MarkerProfile(name, "user mapping", {m: (j,) for m, j in mapping.items()})


def best_profile(joint_names: Sequence[str]) -> tuple[MarkerProfile, dict[str, int], int]:
    """The profile that maps the most of a rig's markers (required ones first, then all, then the
    family's signature, then :data:`PROFILES` order).

    Returns
    -------
    profile : MarkerProfile
    mapped : dict
        marker name → joint index, for every marker the profile maps.
    signature : int
        How many of the family's signature joints (or its namespace) the rig has; 0 when the names only
        happen to fit.
    """
    best = None
    for order, prof in enumerate(PROFILES):
        mapped, _ = prof.resolve(joint_names)
        n_req = sum(m in mapped for m in REQUIRED_MARKERS)
        key = (n_req, len(mapped), prof.matches_signature(joint_names), -order)
        if best is None or key > best[0]:
            best = (key, prof, mapped)
    key, prof, mapped = best
    return prof, mapped, key[2]


def resolve_override(override: Mapping[str, str], joint_names: Sequence[str], source: str | None = None) -> dict[str, int]:
    """``--markers-map`` entries ``{marker: joint name}`` as ``{marker: joint index}``; a joint the rig does
    not have is an :class:`InputError` naming every such entry."""
    extra, _ = profile_from_mapping(override).resolve(joint_names)
    unknown = [m for m in override if m not in extra]
    if unknown:
        raise InputError("markers-map names joints the rig does not have: "
                         + ", ".join(f"{m} -> {override[m]!r}" for m in unknown), source=source, field="markers-map")
    return extra


def detect_profile(
    joint_names: Sequence[str],
    *,
    override: Mapping[str, str] | None = None,
    source: str | None = None,
) -> ResolvedProfile:
    """Choose the marker profile that fits a rig's joint names, and resolve it (names only).

    :func:`celproxy.core.rigs.match_rig` is the full matcher, used when reading a clip: profiles, then
    name rules for any humanoid naming, then the skeleton's structure, with left and right checked by
    geometry.

    Parameters
    ----------
    joint_names : sequence of str
        The skeleton's joint names.
    override : mapping, optional
        ``{marker: joint name}`` entries that replace or add to the detected profile's.

    Raises
    ------
    InputError
        No profile maps the required markers; the message lists the markers that could not be mapped
        and the joint names seen.
    """
    prof, mapped, _ = best_profile(joint_names)
    name = prof.name
    if override:
        mapped = {**mapped, **resolve_override(override, joint_names, source)}
        name = f"{prof.name}+map"
    req_missing = [m for m in REQUIRED_MARKERS if m not in mapped]
    if req_missing:
        raise InputError(
            "unknown rig: could not map markers " + ", ".join(req_missing)
            + "; joints seen: " + ", ".join(joint_names)
            + ". Give a --markers-map file ({marker: joint name}) for this rig.",
            source=source, field="joints",
        )
    markers = tuple(m for m in MARKERS if m in mapped)
    return ResolvedProfile(
        name, markers, tuple(mapped[m] for m in markers),
        tuple(m for m in MARKERS if m not in mapped),
    )


def figure_chain(markers: np.ndarray, names: tuple[str, ...]) -> float:
    """The figure's ankle–pelvis–head chain, metres: the median over frames of its legs (hip–knee–ankle,
    the mean of the two sides), pelvis–neck and neck–head marker distances (pelvis–head where it has no
    neck marker); about :data:`celproxy.core.units.CHAIN_OF_STATURE` × its standing height.

    markers : (N, M, 3) metres, ``names`` (M,) their markers. Raises InputError when the legs, the
    pelvis or the head are missing."""
    need = ("pelvis", "head", "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle")
    missing = [m for m in need if m not in names]
    if missing:
        raise InputError(f"the figure's size needs its {', '.join(missing)} markers", field="markers")
    X = np.asarray(markers, dtype=float)

    def length(*chain: str) -> float:
        cols = [names.index(m) for m in chain]
        return float(np.nanmedian(np.linalg.norm(np.diff(X[:, cols], axis=1), axis=-1).sum(axis=1)))

    legs = 0.5 * (length("l_hip", "l_knee", "l_ankle") + length("r_hip", "r_knee", "r_ankle"))
    trunk = length("pelvis", "neck", "head") if "neck" in names else length("pelvis", "head")
    return legs + trunk


def figure_height(markers: np.ndarray, names: tuple[str, ...]) -> float:
    """The figure's standing height, metres: :func:`figure_chain` over
    :data:`celproxy.core.units.CHAIN_OF_STATURE` (an adult's proportion)."""
    return figure_chain(markers, names) / CHAIN_OF_STATURE
