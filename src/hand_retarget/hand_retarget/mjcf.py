"""MJCF (MuJoCo XML) robot hands as :class:`~hand_retarget.urdf.RobotModel` values, read natively (numpy only).

What is read:

* the kinematic tree of nested ``<body>`` elements (``pos`` and one of ``quat``, ``euler``, ``axisangle``,
  ``xyaxes``, ``zaxis``), honouring ``<compiler angle="radian|degree" eulerseq=...>`` (MuJoCo's default unit is the
  degree);
* ``<include file=...>`` (paths relative to the main model file's directory, as MuJoCo resolves them), spliced in
  before anything else is read;
* ``<default>`` classes (nested classes inherit; an element's ``class``, else the nearest ``childclass`` of its
  bodies, else ``main``) for joints, sites and tendons;
* ``hinge`` and ``slide`` joints with ``range`` / ``limited``; several joints in one body compose in file order about
  their own anchors (``pos``), as in ``mj_kinematics``.  A hinge without limits (``limited="false"``, or no range)
  becomes a ``continuous`` joint bounded at +-pi, like an unlimited URDF joint; an unlimited slide joint is refused
  (its travel would be unbounded);
* named ``<site>`` elements, as links fixed to their body (fingertip sites are the usual task links);
* couplings, as ``<mimic>`` joints of the robot model: ``<equality><joint joint1= joint2= polycoef=>`` (joint1 =
  c0 + c1 joint2; nonlinear terms are refused) and the two-joint fixed tendon of tendon-driven hands whose length is
  held near zero (``|range| <=`` :data:`TENDON_COUPLING_RAD` times its smaller coefficient), a_1 q_1 + a_2 q_2 = 0,
  so joint 1 follows joint 2.  The leader's range is narrowed where needed so that every follower stays inside its
  own range.

MJCF gives no velocity limits, so the robot config's ``safety.v_max`` / ``safety.v_max_default`` applies.
``root`` (a body name) makes that body the root link: joints above it (an arm, a wrist) are not part of the model,
and whatever lies outside its subtree (objects with free joints, the floor) is never read.  Without ``root``, a model
whose world holds one body, floated by a free joint (the usual stand-alone hand: the free joint places the palm in the
world), is rooted at that body; otherwise at the world body.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.transforms import matrix_to_rpy, quat_to_matrix

from .errors import MjcfError, MjcfIncludeError
from .urdf import (
    CONTINUOUS_LIMIT,
    MAX_ELEMENTS,
    MAX_URDF_BYTES,
    Joint,
    Mimic,
    RobotModel,
    check_model,
    narrow_leaders,
    parse_safe_xml,
)

F64 = NDArray[np.float64]
MAX_INCLUDE_DEPTH = 8
MAX_MJCF_ELEMENTS = 8 * MAX_ELEMENTS
JOINT_TYPES = ("hinge", "slide", "ball", "free")
TENDON_COUPLING_RAD = 0.2
"""A two-joint fixed tendon is a coupling when its length range, divided by its smaller coefficient, lies within
this many radians of zero (the Shadow and Adroit hands write +-0.001 m over coefficients of ~0.007 m/rad)."""
WORLD = "world"


@dataclass
class _Compiler:
    degree: bool = True
    eulerseq: str = "xyz"
    autolimits: bool = True


@dataclass
class _Defaults:
    """Attributes per element tag for every default class (parents merged in)."""

    classes: dict[str, dict[str, dict[str, str]]] = field(default_factory=lambda: {"main": {}})

    def attrs(self, el: ET.Element, tag: str, childclass: str, src: str) -> dict[str, str]:
        cls = el.get("class") or childclass
        if cls not in self.classes:
            raise MjcfError(f"{src}: <{tag} name='{el.get('name', '')}'> uses unknown default class '{cls}'")
        out = dict(self.classes[cls].get(tag, {}))
        out.update(el.attrib)
        return out


def _read_text(path: Path, what: str, error: type[MjcfError]) -> str:
    """The UTF-8 text of a model file, size-checked before it is read."""
    if not path.is_file():
        raise error(f"{what}: file {path} does not exist")
    size = path.stat().st_size
    if size > MAX_URDF_BYTES:
        raise error(f"{path}: {size} bytes exceeds the {MAX_URDF_BYTES}-byte model limit")
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 ({exc})") from exc


def _read(path: Path, what: str, error: type[MjcfError]) -> ET.Element:
    return _parse_text(_read_text(path, what, error), str(path), error)


def _parse_text(text: str, source: str, error: type[MjcfError] = MjcfError) -> ET.Element:
    root = parse_safe_xml(text, source, error, "model")
    if root.tag not in ("mujoco", "mujocoinclude"):
        raise error(f"{source}: root element is <{root.tag}>, expected <mujoco>")
    return root


def _expand_includes(el: ET.Element, base: Path, src: str, stack: tuple[Path, ...], count: list[int]) -> None:
    """Replace every ``<include file=>`` below ``el`` by the children of the included file's root, recursively."""
    children = list(el)
    for i in range(len(children) - 1, -1, -1):
        ch = children[i]
        if ch.tag != "include":
            _expand_includes(ch, base, src, stack, count)
            continue
        name = ch.get("file")
        if not name:
            raise MjcfIncludeError(f"{src}: an <include> has no file=")
        path = (base / name).resolve()
        if path in stack:
            raise MjcfIncludeError(f"{src}: <include file='{name}'> includes itself (through {stack[-1].name})")
        if len(stack) >= MAX_INCLUDE_DEPTH:
            raise MjcfIncludeError(f"{src}: includes nested deeper than {MAX_INCLUDE_DEPTH} at '{name}'")
        inc = _read(path, f"{src}: <include file='{name}'>", MjcfIncludeError)
        _expand_includes(inc, base, str(path), stack + (path,), count)
        count[0] += sum(1 for _ in inc.iter())
        if count[0] > MAX_MJCF_ELEMENTS:
            raise MjcfError(f"{src}: more than {MAX_MJCF_ELEMENTS} XML elements after includes")
        el.remove(ch)
        for k, sub in enumerate(list(inc)):
            el.insert(i + k, sub)


def _floats(text: str | None, n: int | Sequence[int], what: str, default: Sequence[float] | None = None) -> F64:
    sizes = (n,) if isinstance(n, int) else tuple(n)
    if text is None:
        if default is None:
            raise MjcfError(f"{what}: missing")
        return np.array(default, dtype=float)
    try:
        vals = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError as exc:
        raise MjcfError(f"{what}: '{text}' is not a list of numbers") from exc
    if vals.size not in sizes or not np.all(np.isfinite(vals)):
        raise MjcfError(f"{what}: '{text}' must be {' or '.join(map(str, sizes))} finite numbers")
    return vals


def _axis_angle(axis: F64, angle: float) -> F64:
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def _orientation(attrs: dict[str, str], comp: _Compiler, what: str) -> F64:
    """Rotation matrix of an element from whichever MJCF orientation attribute it carries (identity if none)."""
    given = [k for k in ("quat", "euler", "axisangle", "xyaxes", "zaxis") if k in attrs]
    if len(given) > 1:
        raise MjcfError(f"{what}: more than one orientation ({', '.join(given)})")
    unit = math.pi / 180.0 if comp.degree else 1.0
    if not given:
        return np.eye(3)
    key = given[0]
    if key == "quat":
        q = _floats(attrs[key], 4, f"{what} quat")
        if np.linalg.norm(q) < 1e-12:
            raise MjcfError(f"{what}: quat must be non-zero")
        return quat_to_matrix(np.roll(q, -1))              # MJCF writes (w, x, y, z)
    if key == "axisangle":
        v = _floats(attrs[key], 4, f"{what} axisangle")
        if np.linalg.norm(v[:3]) < 1e-12:
            raise MjcfError(f"{what}: axisangle axis must be non-zero")
        return _axis_angle(v[:3], float(v[3]) * unit)
    if key == "euler":
        v = _floats(attrs[key], 3, f"{what} euler") * unit
        seq = comp.eulerseq
        r = np.eye(3)
        basis = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}
        for ax, ang in zip(seq, v):
            step = _axis_angle(basis[ax.lower()], float(ang))
            r = r @ step if ax.islower() else step @ r     # lowercase: intrinsic (moving) axes, uppercase: extrinsic
        return r
    if key == "xyaxes":
        v = _floats(attrs[key], 6, f"{what} xyaxes")
        x = v[:3] / max(float(np.linalg.norm(v[:3])), 1e-12)
        y = v[3:] - (v[3:] @ x) * x
        if np.linalg.norm(y) < 1e-9:
            raise MjcfError(f"{what}: xyaxes must be two independent vectors")
        y = y / np.linalg.norm(y)
        return np.stack([x, y, np.cross(x, y)], axis=1)
    z = _floats(attrs[key], 3, f"{what} zaxis")
    if np.linalg.norm(z) < 1e-12:
        raise MjcfError(f"{what}: zaxis must be non-zero")
    z = z / np.linalg.norm(z)
    c = float(np.clip(z[2], -1.0, 1.0))
    axis = np.cross([0.0, 0.0, 1.0], z)
    if np.linalg.norm(axis) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return _axis_angle(axis, math.acos(c))


def _parse_defaults(root: ET.Element, src: str) -> _Defaults:
    d = _Defaults()

    def walk(el: ET.Element, parent: str | None) -> None:
        name = el.get("class") or ("main" if parent is None else None)
        if name is None:
            raise MjcfError(f"{src}: a nested <default> has no class=")
        base = {t: dict(a) for t, a in d.classes.get(parent or "main", {}).items()} if parent else {}
        mine = d.classes.setdefault(name, {})
        for t, a in base.items():
            mine.setdefault(t, {}).update(a)
        for ch in el:
            if ch.tag != "default":
                mine.setdefault(ch.tag, {}).update(ch.attrib)
        for ch in el:
            if ch.tag == "default":
                walk(ch, name)

    for el in root.findall("default"):
        walk(el, None)
    return d


def _compiler(root: ET.Element, src: str) -> _Compiler:
    c = _Compiler()
    for el in root.findall("compiler"):
        ang = el.get("angle")
        if ang is not None:
            if ang not in ("radian", "degree"):
                raise MjcfError(f"{src}: <compiler angle='{ang}'> must be radian or degree")
            c.degree = ang == "degree"
        seq = el.get("eulerseq")
        if seq is not None:
            if len(seq) != 3 or any(ch not in "xyzXYZ" for ch in seq):
                raise MjcfError(f"{src}: <compiler eulerseq='{seq}'> must be three of x, y, z (or X, Y, Z)")
            c.eulerseq = seq
        auto = el.get("autolimits")
        if auto is not None:
            c.autolimits = auto == "true"
    return c


def _limited(attrs: dict[str, str], comp: _Compiler, what: str) -> bool:
    lim = attrs.get("limited", "auto")
    if lim not in ("true", "false", "auto"):
        raise MjcfError(f"{what}: limited='{lim}' must be true, false or auto")
    if lim == "auto":
        return comp.autolimits and "range" in attrs
    return lim == "true"


class _Builder:
    """Turns the body tree below the root body into links and URDF-like joints."""

    def __init__(self, src: str, comp: _Compiler, defaults: _Defaults) -> None:
        self.src, self.comp, self.defaults = src, comp, defaults
        self.links: list[str] = []
        self.joints: dict[str, Joint] = {}
        self.parent_joint: dict[str, Joint] = {}
        self.body_link: dict[str, str] = {}

    def _add_link(self, name: str, what: str) -> None:
        if name in self.links:
            raise MjcfError(f"{self.src}: {what} '{name}' has the name of another body or site")
        self.links.append(name)

    def _add_joint(self, j: Joint) -> None:
        if j.name in self.joints:
            raise MjcfError(f"{self.src}: joint name '{j.name}' is used twice")
        self.joints[j.name] = j
        self.parent_joint[j.child] = j

    def _fixed(self, name: str, parent: str, child: str, pos: F64, rot: F64) -> None:
        self._add_joint(Joint(name, "fixed", parent, child, pos, matrix_to_rpy(rot), np.array([1.0, 0, 0]),
                              0.0, 0.0, None, rot=rot))

    def root(self, name: str) -> None:
        self._add_link(name, "body")

    def body(self, el: ET.Element, parent_link: str, childclass: str, index: int) -> None:
        """Add ``el`` (a child body of ``parent_link``), its joints and sites, then its children."""
        name = el.get("name") or f"{parent_link}/body{index}"
        what = f"{self.src}: body '{name}'"
        cc = el.get("childclass") or childclass
        if cc not in self.defaults.classes:
            raise MjcfError(f"{what}: childclass '{cc}' is not a default class")
        pos = _floats(el.get("pos"), 3, f"{what} pos", (0, 0, 0))
        rot = _orientation(el.attrib, self.comp, what)
        jels = [j for j in el if j.tag in ("joint", "freejoint")]
        prev, prev_anchor = parent_link, np.zeros(3)
        off_pos, off_rot = pos, rot
        for k, jel in enumerate(jels):
            attrs = {"type": "free"} if jel.tag == "freejoint" else self.defaults.attrs(jel, "joint", cc, self.src)
            jname = jel.get("name") or f"{name}/joint{k}"
            jwhat = f"{self.src}: joint '{jname}' (body '{name}')"
            jtype = attrs.get("type", "hinge")
            if jtype not in JOINT_TYPES:
                raise MjcfError(f"{jwhat}: type '{jtype}' is not one of {', '.join(JOINT_TYPES)}")
            if jtype in ("ball", "free"):
                raise MjcfError(f"{jwhat}: {jtype} joints cannot be commanded as one angle; root the model at "
                                f"body '{name}' (model_root: {name}) or below it")
            anchor = _floats(attrs.get("pos"), 3, f"{jwhat} pos", (0, 0, 0))
            axis = _floats(attrs.get("axis"), 3, f"{jwhat} axis", (0, 0, 1))
            if np.linalg.norm(axis) < 1e-9:
                raise MjcfError(f"{jwhat}: axis must be non-zero")
            axis = axis / np.linalg.norm(axis)
            ref = float(_floats(attrs.get("ref"), 1, f"{jwhat} ref", (0.0,))[0])
            if ref != 0.0:
                raise MjcfError(f"{jwhat}: a non-zero ref ({ref}) is not supported")
            unit = math.pi / 180.0 if (jtype == "hinge" and self.comp.degree) else 1.0
            if _limited(attrs, self.comp, jwhat):
                if "range" not in attrs:
                    raise MjcfError(f"{jwhat}: limited joint has no range")
                lo, hi = (_floats(attrs["range"], 2, f"{jwhat} range") * unit).tolist()
                if not lo < hi:
                    raise MjcfError(f"{jwhat}: range lower {lo:g} must be < upper {hi:g}")
                urdf_type = "revolute" if jtype == "hinge" else "prismatic"
            elif jtype == "hinge":
                lo, hi, urdf_type = -CONTINUOUS_LIMIT, CONTINUOUS_LIMIT, "continuous"
            else:
                raise MjcfError(f"{jwhat}: an unlimited slide joint cannot be bounded; give it a range")
            last = k == len(jels) - 1
            child = name if last and not np.any(anchor) else f"{name}/{jname}"
            self._add_link(child, "body" if child == name else "joint frame")
            j_pos = off_pos + off_rot @ (anchor - prev_anchor)
            self._add_joint(Joint(jname, urdf_type, prev, child, j_pos, matrix_to_rpy(off_rot), axis, lo, hi, None,
                                  rot=off_rot))
            prev, prev_anchor, off_pos, off_rot = child, anchor, np.zeros(3), np.eye(3)
        if not jels:
            self._add_link(name, "body")
            self._fixed(f"{name}/fixed", parent_link, name, pos, rot)
        elif prev != name:
            self._add_link(name, "body")
            self._fixed(f"{name}/anchor", prev, name, -prev_anchor, np.eye(3))
        self.body_link[name] = name
        self.sites(el, name, cc)
        for i, ch in enumerate(b for b in el if b.tag == "body"):
            self.body(ch, name, cc, i)

    def sites(self, el: ET.Element, link: str, childclass: str) -> None:
        for s in el.findall("site"):
            sname = s.get("name")
            if not sname:
                continue
            attrs = self.defaults.attrs(s, "site", childclass, self.src)
            what = f"{self.src}: site '{sname}'"
            pos = _floats(attrs.get("pos"), 3, f"{what} pos", (0, 0, 0))
            self._add_link(sname, "site")
            self._fixed(f"{sname}/site", link, sname, pos, _orientation(attrs, self.comp, what))


def _couplings(root: ET.Element, b: _Builder, defaults: _Defaults, comp: _Compiler) -> dict[str, Mimic]:
    """Follower joint -> :class:`Mimic` from joint equalities and near-zero two-joint fixed tendons."""
    src = b.src
    out: dict[str, Mimic] = {}

    def add(follower: str, m: Mimic, what: str) -> None:
        if follower in out:
            raise MjcfError(f"{what}: joint '{follower}' is already coupled to '{out[follower].joint}'")
        out[follower] = m

    for eq in root.findall("equality"):
        for el in eq:
            if el.tag != "joint":
                continue
            attrs = defaults.attrs(el, "equality", "main", src)
            if attrs.get("active", "true") == "false":
                continue
            j1, j2 = attrs.get("joint1"), attrs.get("joint2")
            what = f"{src}: <equality><joint joint1='{j1}' joint2='{j2}'>"
            inside = [j in b.joints for j in (j1, j2) if j]
            if not any(inside):
                continue
            if not j1 or j1 not in b.joints:
                raise MjcfError(f"{what}: joint1 is not a joint of the model")
            if not j2:
                raise MjcfError(f"{what}: locking a joint (no joint2) is not supported")
            if j2 not in b.joints:
                raise MjcfError(f"{what}: joint2 is not a joint of the model (outside the root body?)")
            c = _floats(attrs.get("polycoef"), 5, f"{what} polycoef", (0, 1, 0, 0, 0))
            if np.any(c[2:] != 0):
                raise MjcfError(f"{what}: nonlinear polycoef {c.tolist()} is not supported (linear c0 + c1 q only)")
            add(j1, Mimic(j2, float(c[1]), float(c[0])), what)
    for tendon in root.findall("tendon"):
        for el in tendon.findall("fixed"):
            attrs = defaults.attrs(el, "tendon", "main", src)
            terms = el.findall("joint")
            if len(terms) != 2 or not _limited(attrs, comp, f"{src}: tendon '{el.get('name', '')}'"):
                continue
            names = [t.get("joint", "") for t in terms]
            if not all(n in b.joints for n in names):
                continue
            what = f"{src}: tendon '{el.get('name', '')}'"
            coef = np.array([float(_floats(t.get("coef"), 1, f"{what} coef")[0]) for t in terms])
            lo, hi = _floats(attrs.get("range"), 2, f"{what} range").tolist()
            if np.any(coef == 0) or max(abs(lo), abs(hi)) > TENDON_COUPLING_RAD * float(np.min(np.abs(coef))):
                continue
            add(names[0], Mimic(names[1], float(-coef[1] / coef[0]), float(0.5 * (lo + hi) / coef[0])), what)
    return out


def _find_body(world: ET.Element, name: str) -> tuple[ET.Element, str]:
    """The body called ``name`` and the childclass in force at it."""
    def walk(el: ET.Element, cc: str) -> tuple[ET.Element, str] | None:
        for ch in el:
            if ch.tag != "body":
                continue
            ccc = ch.get("childclass") or cc
            if ch.get("name") == name:
                return ch, ccc
            hit = walk(ch, ccc)
            if hit is not None:
                return hit
        return None

    hit = walk(world, "main")
    if hit is None:
        raise MjcfError(f"no body '{name}' to use as the model root")
    return hit


def _floating_base(world: ET.Element, defaults: _Defaults, src: str) -> str | None:
    """The name of the world's only body when it floats (a free joint places the hand in the world), else None."""
    bodies = [el for el in world if el.tag == "body"]
    if len(bodies) != 1 or not bodies[0].get("name"):
        return None
    body = bodies[0]
    cc = body.get("childclass") or "main"
    for j in body:
        if j.tag == "freejoint" or (j.tag == "joint" and defaults.attrs(j, "joint", cc, src).get("type") == "free"):
            return body.get("name")
    return None


def parse_mjcf(text: str, source: str = "<string>", base_dir: str | os.PathLike[str] = ".",
               root: str | None = None) -> RobotModel:
    """Parse MJCF text (includes resolved against ``base_dir``) into a :class:`RobotModel` rooted at body ``root``
    (default: the world's only body when a free joint floats it, as a hand model's palm usually is; else the world
    body)."""
    top = _parse_text(text, source)
    base = Path(base_dir).resolve()
    stack = (Path(source).resolve(),) if source != "<string>" else ()
    count = [sum(1 for _ in top.iter())]
    _expand_includes(top, base, source, stack, count)
    comp = _compiler(top, source)
    defaults = _parse_defaults(top, source)
    worlds = top.findall("worldbody")
    if not worlds:
        raise MjcfError(f"{source}: no <worldbody>")
    world = ET.Element("worldbody")
    for w in worlds:
        world.extend(list(w))
    b = _Builder(source, comp, defaults)
    if root is None:
        root = _floating_base(world, defaults, source)
    if root is None:
        b.root(WORLD)
        b.sites(world, WORLD, "main")
        for i, ch in enumerate(el for el in world if el.tag == "body"):
            b.body(ch, WORLD, "main", i)
        root_link = WORLD
    else:
        try:
            body, cc = _find_body(world, root)
        except MjcfError as exc:
            raise MjcfError(f"{source}: {exc}") from None
        b.root(root)
        b.sites(body, root, cc)
        for i, ch in enumerate(el for el in body if el.tag == "body"):
            b.body(ch, root, cc, i)
        root_link = root
    if not any(j.moving for j in b.joints.values()):
        raise MjcfError(f"{source}: no hinge or slide joints below body '{root_link}'")
    for follower, m in _couplings(top, b, defaults, comp).items():
        j = b.joints[follower]
        j.mimic = m
    name = top.get("model") or Path(source).stem
    model = RobotModel(name, tuple(b.links), b.joints, root_link, source, b.parent_joint)
    check_model(model, MjcfError)
    narrow_leaders(model, MjcfError)
    return model


def load_mjcf(path: str | os.PathLike[str], root: str | None = None) -> RobotModel:
    """Read an MJCF file (size-checked, includes relative to its directory) into a :class:`RobotModel`."""
    p = Path(path)
    return parse_mjcf(_read_text(p, "MJCF", MjcfError), str(p), p.parent, root)
