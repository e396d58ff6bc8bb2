"""Safe URDF parsing and batched tree kinematics with an analytic Jacobian.

Parsing is defensive: the text is size-limited, any DTD (``<!DOCTYPE``/``<!ENTITY``) is refused before the XML parser
sees it (no entity expansion, no external references), element counts are bounded, and every number is checked to be
finite.  Supported joints: revolute, continuous, prismatic and fixed, with ``<origin xyz rpy>``, ``<axis>``,
``<limit lower upper velocity effort>`` and ``<mimic joint multiplier offset>``.  A ``velocity`` <= 0 (several
published URDFs write ``velocity="0"``) means "not given": the robot config's ``safety.v_max`` then applies.  MJCF
models load into the same :class:`RobotModel` through :mod:`hand_retarget.mjcf`.

:class:`KinematicTree` evaluates every link frame of the tree for B configurations of the *actuated* joints (the
non-fixed, non-mimic ones, in URDF order) level by level: all joints at one depth are composed in one batched step,
so a 16-joint hand costs ~6 numpy steps, not one per joint.  :meth:`KinematicTree.point_jacobian` gives d p_link /
d q_actuated analytically (axis x lever arm for revolute joints, the axis for prismatic ones, mimic joints folded in
through their multipliers).
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.transforms import rpy_to_matrix

from .errors import ModelError, UrdfError

F64 = NDArray[np.float64]

MAX_URDF_BYTES = 4 * 1024 * 1024
MAX_ELEMENTS = 2000
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
_DTD_RE = re.compile(r"<!\s*(DOCTYPE|ENTITY|ELEMENT|ATTLIST)", re.IGNORECASE)
CONTINUOUS_LIMIT = math.pi
"""Position bound used for continuous joints (URDF gives them none; commands must still be bounded)."""


@dataclass(frozen=True)
class Mimic:
    """``<mimic joint= multiplier= offset=>``: this joint = multiplier * joint + offset."""

    joint: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass
class Joint:
    """One URDF joint (angles in radians, prismatic travel in metres)."""

    name: str
    type: str
    parent: str
    child: str
    xyz: F64
    rpy: F64
    axis: F64
    lower: float
    upper: float
    velocity: float | None
    effort: float | None = None
    mimic: Mimic | None = None
    rot: F64 | None = None
    """Exact origin rotation when the source gives one (MJCF quaternions); ``rpy`` is then its roll-pitch-yaw."""

    @property
    def origin_rotation(self) -> F64:
        """Rotation of the joint frame in the parent link frame."""
        return rpy_to_matrix(self.rpy) if self.rot is None else self.rot

    @property
    def moving(self) -> bool:
        """True for joints that have a position (everything but fixed)."""
        return self.type != "fixed"


@dataclass
class RobotModel:
    """A parsed URDF: links, joints (file order) and the root link."""

    name: str
    links: tuple[str, ...]
    joints: dict[str, Joint]
    root: str
    source: str = "<string>"
    parent_joint: dict[str, Joint] = field(default_factory=dict)

    @property
    def actuated(self) -> tuple[str, ...]:
        """Independent joints (moving, not mimic), in URDF order: the robot's command vector."""
        return tuple(j.name for j in self.joints.values() if j.moving and j.mimic is None)

    @property
    def mimic_joints(self) -> tuple[str, ...]:
        """Joints that follow another joint through ``<mimic>``."""
        return tuple(j.name for j in self.joints.values() if j.mimic is not None)

    def limits(self, names: Sequence[str] | None = None) -> tuple[F64, F64]:
        """(lower, upper) position limits of ``names`` (default: the actuated joints)."""
        names = self.actuated if names is None else names
        js = [self.joint(n) for n in names]
        return np.array([j.lower for j in js]), np.array([j.upper for j in js])

    def velocity_limits(self, names: Sequence[str] | None = None) -> F64:
        """URDF velocity limits of ``names`` (NaN where the URDF gives none)."""
        names = self.actuated if names is None else names
        return np.array([np.nan if self.joint(n).velocity is None else self.joint(n).velocity for n in names])

    def joint(self, name: str) -> Joint:
        """The joint called ``name``; :class:`UrdfError` lists the known joints otherwise."""
        if name not in self.joints:
            raise UrdfError(f"{self.source}: no joint '{name}' in robot '{self.name}' "
                            f"(joints: {', '.join(self.joints)})")
        return self.joints[name]

    def check_link(self, name: str) -> str:
        """Return ``name`` if it is a link of the model, else raise :class:`UrdfError` listing the links."""
        if name not in self.links:
            raise UrdfError(f"{self.source}: no link '{name}' in robot '{self.name}' (links: {', '.join(self.links)})")
        return name

    def subtree(self, link: str) -> RobotModel:
        """The part of the model below ``link``, with ``link`` as its root (joints above it dropped)."""
        self.check_link(link)
        keep = [ln for ln in self.links if ln == link or any(j.parent == link for j in self.chain(ln))]
        keep_set = set(keep)
        joints = {n: j for n, j in self.joints.items() if j.child in keep_set and j.child != link}
        for j in joints.values():
            if j.mimic is not None and j.mimic.joint not in joints:
                raise UrdfError(f"{self.source}: joint '{j.name}' below '{link}' mimics '{j.mimic.joint}' above it")
        return RobotModel(self.name, tuple(keep), joints, link, self.source,
                          {j.child: j for j in joints.values()})

    def with_points(self, points: Mapping[str, tuple[str, Sequence[float]]]) -> RobotModel:
        """A copy with named points (name -> (link, xyz in that link's frame)) added as links fixed to their link.

        Some descriptions carry no link or site at a fingertip (or at the wrist); a point puts one there, so vector
        pairs and the frame fit can name it like any other link.
        """
        links, joints, parent_joint = list(self.links), dict(self.joints), dict(self.parent_joint)
        for name, (link, xyz) in points.items():
            if name in links:
                raise UrdfError(f"{self.source}: point '{name}' has the name of a link of robot '{self.name}'")
            self.check_link(link)
            pos = np.asarray(xyz, dtype=float)
            if pos.shape != (3,) or not np.all(np.isfinite(pos)):
                raise UrdfError(f"{self.source}: point '{name}': xyz must be 3 finite numbers, got {xyz!r}")
            jname = f"{name}/point"
            if jname in joints:
                raise UrdfError(f"{self.source}: point '{name}': joint name '{jname}' is taken")
            j = Joint(jname, "fixed", link, name, pos, np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.0, 0.0, None)
            links.append(name)
            joints[jname] = j
            parent_joint[name] = j
        return RobotModel(self.name, tuple(links), joints, self.root, self.source, parent_joint)

    def chain(self, link: str) -> list[Joint]:
        """Joints from the root down to ``link`` (root first)."""
        self.check_link(link)
        out: list[Joint] = []
        cur = link
        while cur in self.parent_joint:
            j = self.parent_joint[cur]
            out.append(j)
            cur = j.parent
        return out[::-1]


def _floats(text: str | None, n: int, what: str, default: Sequence[float]) -> F64:
    if text is None:
        return np.array(default, dtype=float)
    try:
        vals = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError as exc:
        raise UrdfError(f"{what}: '{text}' is not {n} numbers") from exc
    if vals.size != n or not np.all(np.isfinite(vals)):
        raise UrdfError(f"{what}: '{text}' must be {n} finite numbers")
    return vals


@overload
def _float_attr(el: ET.Element, key: str, what: str, default: float) -> float: ...
@overload
def _float_attr(el: ET.Element, key: str, what: str, default: None) -> float | None: ...
def _float_attr(el: ET.Element, key: str, what: str, default: float | None) -> float | None:
    """The finite number in attribute ``key`` of ``el``, or ``default`` when it is absent."""
    s = el.get(key)
    if s is None:
        return default
    try:
        v = float(s)
    except ValueError as exc:
        raise UrdfError(f"{what}: {key}='{s}' is not a number") from exc
    if not math.isfinite(v):
        raise UrdfError(f"{what}: {key}='{s}' must be finite")
    return v


def _parse_joint(el: ET.Element, src: str) -> Joint:
    name = el.get("name")
    if not name:
        raise UrdfError(f"{src}: a <joint> has no name")
    what = f"{src}: joint '{name}'"
    jtype = el.get("type")
    if jtype not in JOINT_TYPES:
        raise UrdfError(f"{what}: type '{jtype}' is not one of {', '.join(JOINT_TYPES)}")
    parent, child = el.find("parent"), el.find("child")
    if parent is None or not parent.get("link") or child is None or not child.get("link"):
        raise UrdfError(f"{what}: needs <parent link=...> and <child link=...>")
    origin = el.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, 3, f"{what} origin xyz", (0, 0, 0))
    rpy = _floats(origin.get("rpy") if origin is not None else None, 3, f"{what} origin rpy", (0, 0, 0))
    ax_el = el.find("axis")
    axis = _floats(ax_el.get("xyz") if ax_el is not None else None, 3, f"{what} axis", (1, 0, 0))
    norm = float(np.linalg.norm(axis))
    if jtype != "fixed" and norm < 1e-9:
        raise UrdfError(f"{what}: axis must be non-zero")
    axis = axis / norm if norm > 0 else axis
    lim = el.find("limit")
    lower = upper = 0.0
    velocity = effort = None
    if lim is not None:
        velocity = _float_attr(lim, "velocity", f"{what} limit", None)
        effort = _float_attr(lim, "effort", f"{what} limit", None)
        if velocity is not None and velocity <= 0:
            velocity = None       # "not given": the config's safety.v_max applies
    if jtype in ("revolute", "prismatic"):
        if lim is None or lim.get("lower") is None or lim.get("upper") is None:
            raise UrdfError(f"{what}: a {jtype} joint needs <limit lower= upper=>")
        lower = float(_float_attr(lim, "lower", f"{what} limit", 0.0))
        upper = float(_float_attr(lim, "upper", f"{what} limit", 0.0))
        if not lower < upper:
            raise UrdfError(f"{what}: limit lower {lower} must be < upper {upper}")
    elif jtype == "continuous":
        lower, upper = -CONTINUOUS_LIMIT, CONTINUOUS_LIMIT
        if lim is not None and lim.get("lower") is not None and lim.get("upper") is not None:
            lower = float(_float_attr(lim, "lower", f"{what} limit", -CONTINUOUS_LIMIT))
            upper = float(_float_attr(lim, "upper", f"{what} limit", CONTINUOUS_LIMIT))
    mimic = None
    mim = el.find("mimic")
    if mim is not None:
        if jtype == "fixed":
            raise UrdfError(f"{what}: a fixed joint cannot mimic")
        if not mim.get("joint"):
            raise UrdfError(f"{what}: <mimic> needs joint=")
        mimic = Mimic(mim.get("joint", ""), float(_float_attr(mim, "multiplier", f"{what} mimic", 1.0)),
                      float(_float_attr(mim, "offset", f"{what} mimic", 0.0)))
    return Joint(name, jtype, parent.get("link", ""), child.get("link", ""), xyz, rpy, axis, lower, upper,
                 velocity, effort, mimic)


def parse_safe_xml(text: str, source: str, error: type[ModelError], kind: str) -> ET.Element:
    """The root element of a robot description's XML text, refusing oversize text, DTD/entity declarations (entity
    expansion attacks) and malformed XML with ``error`` naming ``source``; ``kind`` names the format in messages."""
    if len(text) > MAX_URDF_BYTES:
        raise error(f"{source}: {len(text)} characters exceeds the {MAX_URDF_BYTES}-byte {kind} limit")
    if _DTD_RE.search(text):
        raise error(f"{source}: DTD/entity declarations are not allowed in a {kind} (refused for safety)")
    try:
        return ET.fromstring(text)
    except ET.ParseError as exc:
        raise error(f"{source}: malformed XML: {exc}") from exc


def parse_urdf(text: str | bytes, source: str = "<string>") -> RobotModel:
    """Parse URDF text into a :class:`RobotModel`, refusing DTDs, oversize input and inconsistent trees."""
    if isinstance(text, bytes):
        if len(text) > MAX_URDF_BYTES:
            raise UrdfError(f"{source}: {len(text)} bytes exceeds the {MAX_URDF_BYTES}-byte URDF limit")
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise UrdfError(f"{source}: not UTF-8 ({exc})") from exc
    root = parse_safe_xml(text, source, UrdfError, "URDF")
    if root.tag != "robot":
        raise UrdfError(f"{source}: root element is <{root.tag}>, expected <robot>")
    n_el = sum(1 for _ in root.iter())
    if n_el > MAX_ELEMENTS:
        raise UrdfError(f"{source}: {n_el} XML elements exceeds the limit of {MAX_ELEMENTS}")
    name = root.get("name") or "robot"
    links: list[str] = []
    for el in root.findall("link"):
        ln = el.get("name")
        if not ln:
            raise UrdfError(f"{source}: a <link> has no name")
        if ln in links:
            raise UrdfError(f"{source}: link '{ln}' is defined twice")
        links.append(ln)
    if not links:
        raise UrdfError(f"{source}: robot '{name}' has no links")
    joints: dict[str, Joint] = {}
    parent_joint: dict[str, Joint] = {}
    for el in root.findall("joint"):
        j = _parse_joint(el, source)
        if j.name in joints:
            raise UrdfError(f"{source}: joint '{j.name}' is defined twice")
        for role, ln in (("parent", j.parent), ("child", j.child)):
            if ln not in links:
                raise UrdfError(f"{source}: joint '{j.name}' {role} link '{ln}' is not defined")
        if j.child in parent_joint:
            raise UrdfError(f"{source}: link '{j.child}' has two parent joints "
                            f"('{parent_joint[j.child].name}' and '{j.name}')")
        joints[j.name] = j
        parent_joint[j.child] = j
    roots = [ln for ln in links if ln not in parent_joint]
    if len(roots) != 1:
        raise UrdfError(f"{source}: the link tree must have exactly one root, found {roots or 'none (a cycle)'}")
    model = RobotModel(name, tuple(links), joints, roots[0], source, parent_joint)
    check_model(model, UrdfError)
    narrow_leaders(model, UrdfError)
    return model


def narrow_leaders(model: RobotModel, error: type[ModelError] = UrdfError) -> None:
    """Shrink each mimic leader's range so that every follower stays inside its own range (commands then respect
    the limits of the coupled joints too); a follower of a continuous joint leaves its leader as it is."""
    for j in model.joints.values():
        if j.mimic is None or j.mimic.multiplier == 0 or j.type == "continuous":
            continue
        lead = model.joints[j.mimic.joint]
        a, c = j.mimic.multiplier, j.mimic.offset
        lo, hi = sorted(((j.lower - c) / a, (j.upper - c) / a))
        new_lo, new_hi = max(lead.lower, lo), min(lead.upper, hi)
        if not new_lo < new_hi:
            raise error(f"{model.source}: the coupling of '{j.name}' to '{lead.name}' leaves '{lead.name}' no range")
        lead.lower, lead.upper = new_lo, new_hi


def check_model(model: RobotModel, error: type[ModelError] = UrdfError) -> None:
    """Refuse mimic joints of unknown, fixed or cyclic sources and kinematic loops (raising ``error``)."""
    source, joints, links, parent_joint = model.source, model.joints, model.links, model.parent_joint
    for j in joints.values():
        if j.mimic is not None:
            src = joints.get(j.mimic.joint)
            if src is None:
                raise error(f"{source}: joint '{j.name}' mimics unknown joint '{j.mimic.joint}'")
            if not src.moving:
                raise error(f"{source}: joint '{j.name}' mimics fixed joint '{src.name}'")
            seen = {j.name}
            while src.mimic is not None:
                if src.name in seen:
                    raise error(f"{source}: mimic cycle through joint '{src.name}'")
                seen.add(src.name)
                src = joints[src.mimic.joint]
    for ln in links:  # every link must reach the root (no cycles)
        seen_l = {ln}
        cur = ln
        while cur in parent_joint:
            cur = parent_joint[cur].parent
            if cur in seen_l:
                raise error(f"{source}: kinematic loop through link '{cur}'")
            seen_l.add(cur)


def load_urdf(path: str | os.PathLike[str]) -> RobotModel:
    """Read and parse a URDF file (size-checked before reading)."""
    p = Path(path)
    if not p.is_file():
        raise UrdfError(f"URDF file {p} does not exist")
    size = p.stat().st_size
    if size > MAX_URDF_BYTES:
        raise UrdfError(f"{p}: {size} bytes exceeds the {MAX_URDF_BYTES}-byte URDF limit")
    return parse_urdf(p.read_bytes(), str(p))


def _skew(v: F64) -> F64:
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = np.zeros_like(x)
    return np.stack([o, -z, y, z, o, -x, -y, x, o], axis=-1).reshape(v.shape[:-1] + (3, 3))


@dataclass
class _Level:
    joint: NDArray[np.intp]    # index into KinematicTree.joint_names (moving joints only)
    parent: NDArray[np.intp]   # anchor link index of the joint's parent link
    child: NDArray[np.intp]    # child link index
    r_orig: F64                # (n, 3, 3) anchor -> joint frame (fixed joints in between folded in)
    p_orig: F64                # (n, 3)
    k: F64                     # (n, 3, 3) skew(axis) for revolute-like joints, 0 otherwise
    k2: F64                    # (n, 3, 3)
    slide: F64                 # (n, 3) axis for prismatic joints, 0 otherwise
    has_slide: bool            # any prismatic joint in this level


class KinematicTree:
    """Batched forward kinematics and point Jacobians of a :class:`RobotModel` over its actuated joints.

    Links hanging off fixed joints are folded into their nearest moving ancestor (an *anchor*), so the levels hold
    moving joints only; the other links are placed in one batched step at the end.
    """

    def __init__(self, model: RobotModel) -> None:
        self.model = model
        self.link_names = model.links
        self.link_index = {n: i for i, n in enumerate(model.links)}
        self.joint_names = tuple(model.joints)
        jidx = {n: i for i, n in enumerate(self.joint_names)}
        self.actuated = model.actuated
        act = {n: i for i, n in enumerate(self.actuated)}
        nj, na, nl = len(self.joint_names), len(self.actuated), len(model.links)
        # full joint value = M @ q_actuated + c (mimic chains resolved; fixed joints stay 0)
        self.M = np.zeros((nj, na))
        self.c = np.zeros(nj)
        for n, j in model.joints.items():
            if not j.moving:
                continue
            mult, off, cur = 1.0, 0.0, j
            while cur.mimic is not None:
                off += mult * cur.mimic.offset
                mult *= cur.mimic.multiplier
                cur = model.joints[cur.mimic.joint]
            self.M[jidx[n], act[cur.name]] = mult
            self.c[jidx[n]] = off
        # anchors: for each link, the nearest ancestor-or-self reached through a moving joint (or the root),
        # with the fixed transform from that anchor to the link
        anchor = np.zeros(nl, dtype=np.intp)
        fix_r = np.empty((nl, 3, 3))
        fix_p = np.empty((nl, 3))
        depth = np.zeros(nl, dtype=int)
        for ln in model.links:
            i = self.link_index[ln]
            r, p, link = np.eye(3), np.zeros(3), ln
            while link in model.parent_joint and not model.parent_joint[link].moving:
                pj = model.parent_joint[link]
                r_o = pj.origin_rotation
                p = pj.xyz + r_o @ p
                r = r_o @ r
                link = pj.parent
            anchor[i], fix_r[i], fix_p[i] = self.link_index[link], r, p
            depth[i] = sum(1 for j in model.chain(ln) if j.moving)
        self.anchor, self.fix_r, self.fix_p = anchor, fix_r, fix_p
        self.revolute = np.array([model.joints[n].type in ("revolute", "continuous") for n in self.joint_names],
                                 dtype=bool)
        self.prismatic = np.array([model.joints[n].type == "prismatic" for n in self.joint_names], dtype=bool)
        self.axis = np.stack([model.joints[n].axis for n in self.joint_names]) if nj else np.zeros((0, 3))
        self.moving = np.array([model.joints[n].moving for n in self.joint_names], dtype=bool)
        self.joint_child = np.array([self.link_index[model.joints[n].child] for n in self.joint_names], dtype=np.intp)
        self.levels: list[_Level] = []
        for d in range(1, int(depth.max()) + 1 if nl else 1):
            jj = [model.parent_joint[ln] for ln in model.links
                  if ln in model.parent_joint and model.parent_joint[ln].moving and depth[self.link_index[ln]] == d]
            if not jj:
                continue
            js = [jidx[j.name] for j in jj]
            par = [self.link_index[j.parent] for j in jj]
            r_orig = np.stack([fix_r[p] @ j.origin_rotation for p, j in zip(par, jj)])
            p_orig = np.stack([fix_p[p] + fix_r[p] @ j.xyz for p, j in zip(par, jj)])
            k = _skew(self.axis[js]) * self.revolute[js][:, None, None]
            self.levels.append(_Level(
                joint=np.array(js, dtype=np.intp), parent=anchor[par], child=np.array(
                    [self.link_index[j.child] for j in jj], dtype=np.intp),
                r_orig=r_orig, p_orig=p_orig, k=k, k2=k @ k, slide=self.axis[js] * self.prismatic[js][:, None],
                has_slide=bool(self.prismatic[js].any())))
        self._non_anchor = np.array([i for i in range(nl) if anchor[i] != i], dtype=np.intp)
        # ancestors[l, j]: moving joint j lies on the chain from the root to link l
        self.ancestors = np.zeros((nl, nj), dtype=bool)
        for ln in model.links:
            for j in model.chain(ln):
                self.ancestors[self.link_index[ln], jidx[j.name]] = j.moving
        self._mov = np.flatnonzero(self.moving)
        self.lower, self.upper = model.limits(self.actuated)

    def full_joints(self, q: ArrayLike) -> F64:
        """(B, n_actuated) -> (B, n_joints) values of every joint (mimic joints follow, fixed are 0)."""
        q = np.asarray(q, dtype=float)
        return q @ self.M.T + self.c

    def fk(self, q: ArrayLike) -> tuple[F64, F64]:
        """Link rotations (B, L, 3, 3) and origins (B, L, 3) in the root frame for (B, n_act) or (n_act,) ``q``."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            q = q[None]
        if q.ndim != 2 or q.shape[-1] != len(self.actuated):
            raise UrdfError(f"expected (B, {len(self.actuated)}) actuated joint values, got {q.shape}")
        b = q.shape[0]
        qf = self.full_joints(q)
        nl = len(self.link_names)
        link_r = np.empty((b, nl, 3, 3))
        link_p = np.empty((b, nl, 3))
        root = self.link_index[self.model.root]
        link_r[:, root] = np.eye(3)
        link_p[:, root] = 0.0
        for lv in self.levels:
            a = qf[:, lv.joint][..., None, None]                           # (B, n, 1, 1)
            r_par = link_r[:, lv.parent]
            r_o = r_par @ lv.r_orig
            link_r[:, lv.child] = r_o + r_o @ (np.sin(a) * lv.k + (1.0 - np.cos(a)) * lv.k2)
            p = link_p[:, lv.parent] + (r_par @ lv.p_orig[..., None])[..., 0]
            if lv.has_slide:
                p = p + (r_o @ (lv.slide[None] * a[..., 0])[..., None])[..., 0]
            link_p[:, lv.child] = p
        if self._non_anchor.size:
            na = self._non_anchor
            ra = link_r[:, self.anchor[na]]
            link_r[:, na] = ra @ self.fix_r[na]
            link_p[:, na] = link_p[:, self.anchor[na]] + (ra @ self.fix_p[na][..., None])[..., 0]
        return link_r, link_p

    def link_ids(self, names: Sequence[str]) -> NDArray[np.intp]:
        """Indices of link ``names`` (UrdfError on an unknown link)."""
        return np.array([self.link_index[self.model.check_link(n)] for n in names], dtype=np.intp)

    def point_jacobian(self, link_r: F64, link_p: F64, links: NDArray[np.intp]) -> F64:
        """d p_link / d q_actuated for link origins ``links``: (B, P, 3, n_actuated), from an :meth:`fk` result."""
        mov = self._mov
        jc = self.joint_child[mov]
        w = (link_r[:, jc] @ self.axis[mov][..., None])[..., 0]           # world axes (B, J, 3)
        lever = link_p[:, links, None, :] - link_p[:, None, jc]           # (B, P, J, 3)
        wx, wy, wz = w[:, None, :, 0], w[:, None, :, 1], w[:, None, :, 2]
        lx, ly, lz = lever[..., 0], lever[..., 1], lever[..., 2]
        rev = self.revolute[mov]
        pri = self.prismatic[mov]
        col = np.stack([wy * lz - wz * ly, wz * lx - wx * lz, wx * ly - wy * lx], axis=-1) * rev[:, None]
        if pri.any():
            col = col + w[:, None] * pri[:, None]
        col = col * self.ancestors[links][:, mov][None, :, :, None]
        return np.einsum("bpjk,ja->bpka", col, self.M[mov])
