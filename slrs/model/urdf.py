"""Robot description files: finding them, reading a URDF (or xacro) safely, its joints and collision geometry.

`package://` URIs resolve from installed wheels (nothing is downloaded). Before yourdfpy parses a file, its XML
is checked for what the parser would crash on (missing attributes, unknown joint types, xacro left unexpanded),
so a bad file is one line naming the file and the element. The joints' limits, axes and the values of joints
off the planned chain (`held_values`), the links' collision meshes and an SRDF's disabled collision pairs are
read here; slrs.model.robot turns them into a `Robot`.
"""

from __future__ import annotations

import hashlib
import importlib.util
import io
import site
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh
import yourdfpy
from lxml import etree

from slrs.core.errors import SlrsError
from slrs.geometry.transforms import axis_angle_matrices


class RobotError(SlrsError):
    """The robot description cannot be used (missing file, not a serial arm, ...)."""


PACKAGE_PREFIX = "package://"


def _share_dirs() -> list[Path]:
    """Folders where cmeel/ROS-style wheels install `share/<package>`."""
    roots = [Path(p) for p in site.getsitepackages()] + [Path(site.getusersitepackages())]
    roots += [Path(p) for p in sys.path if p]
    out: list[Path] = []
    for r in roots:
        for cand in (r / "cmeel.prefix" / "share", r.parent.parent.parent / "share"):
            if cand.is_dir() and cand not in out:
                out.append(cand)
    return out


def resolve_uri(uri: str, base_dir: Path | None = None) -> Path:
    """Turn a `package://pkg/rest`, `file://` or relative URI into a file on disk.

    `package://` URIs are looked up in installed packages (cmeel `share/`
    folders, then importable Python packages), so robot models come from
    pip-installed wheels and nothing is downloaded.
    """
    if uri.startswith(PACKAGE_PREFIX):
        pkg, _, rest = uri[len(PACKAGE_PREFIX):].partition("/")
        for share in _share_dirs():
            cand = share / pkg / rest
            if cand.exists():
                return cand
        spec = importlib.util.find_spec(pkg) if pkg.isidentifier() else None
        if spec is not None and spec.submodule_search_locations:
            for loc in spec.submodule_search_locations:
                cand = Path(loc) / rest
                if cand.exists():
                    return cand
        if base_dir is not None:
            # Common layout: the URDF lives inside the package it names.
            for parent in [base_dir, *base_dir.parents]:
                if parent.name == pkg and (parent / rest).exists():
                    return parent / rest
        raise RobotError(f"cannot resolve {uri!r}: no installed package {pkg!r} contains {rest!r}")
    if uri.startswith("file://"):
        uri = uri[len("file://"):]
    p = Path(uri)
    if not p.is_absolute() and base_dir is not None:
        p = base_dir / p
    if not p.exists():
        raise RobotError(f"file not found: {p}")
    return p


# The attributes each collision shape needs (yourdfpy's parser raises a bare KeyError without them).
_SHAPE_ATTRIBUTES = {"box": ("size",), "cylinder": ("radius", "length"), "sphere": ("radius",), "mesh": ("filename",)}
XACRO_NS = "{http://www.ros.org/wiki/xacro}"
_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "planar", "floating")
ACTUATED = ("revolute", "continuous", "prismatic")


def _check_elements(urdf_path: Path, root: etree._Element) -> None:
    """Refuse, naming the element, what yourdfpy's parser would crash on with an anonymous exception."""
    if root.tag != "robot":
        raise RobotError(f"{urdf_path}: the root element is <{root.tag}>, not <robot>")
    if not root.get("name"):
        raise RobotError(f"{urdf_path}: <robot> has no name attribute")
    declared = set()
    for i, link in enumerate(root.iterfind("link")):
        name = link.get("name")
        if not name:
            raise RobotError(f"{urdf_path}: <link> number {i + 1} has no name attribute")
        declared.add(name)
        for col in link.iterfind("collision"):
            geom = col.find("geometry")
            if geom is None:
                raise RobotError(f"{urdf_path}: link {name!r}: <collision> without <geometry>")
            shapes = [c for c in geom if isinstance(c.tag, str)]  # skip comments
            if not shapes:
                raise RobotError(f"{urdf_path}: link {name!r}: empty <geometry>")
            shape = shapes[0]
            if shape.tag not in _SHAPE_ATTRIBUTES:
                raise RobotError(f"{urdf_path}: link {name!r}: unsupported geometry <{shape.tag}>")
            for attr in _SHAPE_ATTRIBUTES[shape.tag]:
                if shape.get(attr) is None:
                    raise RobotError(f"{urdf_path}: link {name!r}: <{shape.tag}> has no {attr!r} attribute")
    for i, joint in enumerate(root.iterfind("joint")):
        name = joint.get("name")
        if not name:
            raise RobotError(f"{urdf_path}: <joint> number {i + 1} has no name attribute")
        if joint.get("type") not in _JOINT_TYPES:
            raise RobotError(f"{urdf_path}: joint {name!r} has type {joint.get('type')!r}; "
                             f"slrs supports {', '.join(_JOINT_TYPES)} joints")
        for end in ("parent", "child"):
            el = joint.find(end)
            link = None if el is None else el.get("link")
            if not link:
                raise RobotError(f"{urdf_path}: joint {name!r} has no <{end} link=\"...\"/>")
            if link not in declared:
                raise RobotError(f"{urdf_path}: joint {name!r}: {end} link {link!r} is not declared")


def _xml(urdf_path: Path, raw: bytes) -> etree._Element:
    try:
        # Strict: yourdfpy alone would fall back to lxml's recovering parser and accept broken files.
        return etree.fromstring(raw, etree.XMLParser(resolve_entities=False, no_network=True))
    except etree.XMLSyntaxError as e:
        raise RobotError(f"{urdf_path}: not valid XML ({e})") from None


def _is_xacro(root: etree._Element) -> bool:
    return any(isinstance(el.tag, str) and el.tag.startswith(XACRO_NS) for el in root.iter())


def urdf_bytes(urdf_path: Path) -> bytes:
    """A robot description file's URDF: the file itself, or, for a xacro file (one with <xacro:...> elements),
    its expansion by xacrodoc, with includes relative to the file's folder and default arguments."""
    urdf_path = Path(urdf_path)
    raw = urdf_path.read_bytes()
    root = _xml(urdf_path, raw)
    if not _is_xacro(root):
        return raw
    from xacrodoc import XacroDoc  # a core dependency, imported only for xacro files (it loads xacro)

    for inc in root.iter(XACRO_NS + "include"):
        name = inc.get("filename") or ""
        if name and not name.startswith(("/", "$(", "package://", "file://")):
            inc.set("filename", str((urdf_path.parent / name).resolve()))
    try:
        text = XacroDoc.from_string(etree.tostring(root, encoding="unicode"), resolve_packages=False).to_urdf_string()
    except Exception as e:  # noqa: BLE001  # xacro raises its own and Python's exceptions on bad macros
        first = str(e).splitlines()[0][:200] if str(e) else ""
        raise RobotError(f"{urdf_path}: a xacro file that xacro cannot expand ({type(e).__name__}: {first}); "
                         f"expand it yourself (`xacro {urdf_path.name} > robot.urdf`) and name the URDF") from None
    return text.encode()


def read_urdf(urdf_path: Path, raw: bytes) -> yourdfpy.Robot:
    """The links and joints of a URDF (already expanded, if it was xacro), as yourdfpy reads them (no meshes,
    no scene graph)."""
    root = _xml(urdf_path, raw)
    _check_elements(urdf_path, root)
    try:
        urdf = yourdfpy.URDF.load(io.BytesIO(raw), build_scene_graph=False, build_collision_scene_graph=False,
                                  load_meshes=False, load_collision_meshes=False)
    except (KeyError, AttributeError, IndexError, TypeError, ValueError) as e:  # e.g. a number that is not one
        raise RobotError(f"{urdf_path}: malformed URDF ({type(e).__name__}: {e})") from None
    return urdf.robot


def origin_matrix(T: np.ndarray | None) -> np.ndarray:
    """A URDF origin as a 4x4 transform (identity when the element has none)."""
    return np.eye(4) if T is None else np.asarray(T, dtype=float)


MAX_FACES = 2_000_000  # triangles in one link's collision geometry; more would take minutes to check


def geometry_mesh(geom: yourdfpy.Geometry, base_dir: Path, where: str) -> trimesh.Trimesh:
    """A collision shape as a mesh in its link frame; `where` (file and link) starts every error."""
    if geom.mesh is not None:
        path = resolve_uri(geom.mesh.filename, base_dir)
        todo = "give the link a collision mesh slrs can read (an .stl or .obj, or a box)"
        try:
            mesh = trimesh.load(path, force="mesh")
        except Exception as e:  # trimesh raises many kinds on garbage; all mean "not a mesh"  # noqa: BLE001
            raise RobotError(f"{where}: {path}: not a readable mesh ({type(e).__name__}: {str(e)[:120]}); "
                             f"{todo}") from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or not np.isfinite(mesh.vertices).all():
            raise RobotError(f"{where}: {path}: not a mesh (no faces, or non-finite vertices); {todo}")
        if len(mesh.faces) > MAX_FACES:
            raise RobotError(f"{where}: {path}: {len(mesh.faces)} triangles (at most {MAX_FACES}); give the link "
                             f"a simplified collision mesh (its convex hull, or a decimated copy)")
        if geom.mesh.scale is not None:
            mesh.apply_scale(geom.mesh.scale)
        return mesh
    if geom.box is not None:
        return trimesh.creation.box(extents=geom.box.size)
    if geom.cylinder is not None:
        return trimesh.creation.cylinder(radius=geom.cylinder.radius, height=geom.cylinder.length, sections=24)
    return trimesh.creation.icosphere(subdivisions=2, radius=geom.sphere.radius)


def joint_limits(j: yourdfpy.Joint) -> tuple[float, float]:
    """A joint's range: its URDF limits, or +-pi for a continuous joint or one without limits."""
    lim = j.limit
    if j.type == "continuous" or lim is None:
        return -np.pi, np.pi
    lo = -np.pi if lim.lower is None else float(lim.lower)
    hi = np.pi if lim.upper is None else float(lim.upper)
    return lo, hi


def joint_axis(urdf_path: Path, j: yourdfpy.Joint) -> np.ndarray:
    """A joint's unit axis; a zero or malformed axis is an error naming the file and the joint."""
    ax = np.asarray(j.axis, dtype=float)
    if ax.shape != (3,) or not np.linalg.norm(ax) > 0:
        raise RobotError(f"{urdf_path}: joint {j.name!r}: axis {ax.tolist()} is not a nonzero 3-vector")
    return ax / np.linalg.norm(ax)


def joint_motion(urdf_path: Path, j: yourdfpy.Joint, value: float) -> np.ndarray:
    """The (4,4) motion of a joint at `value` (after its origin): a turn, a slide, or none."""
    T = np.eye(4)
    if j.type in ("revolute", "continuous"):
        T[:3, :3] = axis_angle_matrices(joint_axis(urdf_path, j), np.array([value]))[0]
    elif j.type == "prismatic":
        T[:3, 3] = joint_axis(urdf_path, j) * value
    return T


def group_states(urdf_path: Path) -> dict[str, dict[str, float]]:
    """The `<group_state>` entries of the SRDF beside a URDF: name -> {joint: value} (empty if no SRDF).

    States of the same name in different groups (an "open" of each hand) are merged."""
    srdf = Path(urdf_path).with_suffix(".srdf")
    if not srdf.is_file():
        return {}
    root = _srdf_root(srdf)
    out: dict[str, dict[str, float]] = {}
    for st in root.iter("group_state"):
        name = st.get("name") or ""
        for jt in st.iter("joint"):
            try:
                val = float(str(jt.get("value")).split()[0])
            except (ValueError, IndexError):
                raise RobotError(f"{srdf}: group_state {name!r}: joint {jt.get('name')!r} has value "
                                 f"{jt.get('value')!r}, not a number") from None
            out.setdefault(name, {})[str(jt.get("name"))] = val
    return out


def held_values(urdf_path: Path, joints: list[yourdfpy.Joint], chain_joints: set[str],
                 fixed_joints: dict[str, float], fixed_state: str | None) -> dict[str, float]:
    """The value every actuated joint off the chain is held at: `fixed_joints`, else the SRDF group state
    `fixed_state`, else zero (or the limit nearest it); a mimic joint follows its leader."""
    by_name = {j.name: j for j in joints}
    off = [j for j in joints if j.type in ACTUATED and j.name not in chain_joints]
    for name, val in fixed_joints.items():
        j = by_name.get(name)
        if j is None:
            raise RobotError(f"{urdf_path}: fixed_joints: {name!r} is not a joint of this URDF; joints off the "
                             f"chain: {', '.join(x.name for x in off) or 'none'}")
        if name in chain_joints:
            raise RobotError(f"{urdf_path}: fixed_joints: {name!r} is on the chain to the tool link, which slrs "
                             f"plans for; name a joint off it (value {val})")
        if j.type not in ACTUATED:
            raise RobotError(f"{urdf_path}: fixed_joints: {name!r} is a {j.type} joint; only revolute, continuous "
                             f"and prismatic joints take a value (value {val})")
    state: dict[str, float] = {}
    if fixed_state is not None:
        states = group_states(urdf_path)
        if fixed_state not in states:
            raise RobotError(f"{urdf_path.with_suffix('.srdf')}: fixed_state: no group_state {fixed_state!r}; "
                             f"states: {', '.join(states) or 'none (no SRDF beside the URDF)'}")
        state = states[fixed_state]
    for j in joints:
        if j.mimic is not None and j.name in chain_joints:
            raise RobotError(f"{urdf_path}: joint {j.name!r} on the chain to the tool link mimics "
                             f"{j.mimic.joint!r}; slrs plans independent joints only")
    held: dict[str, float] = {}
    for j in off:
        if j.mimic is not None:
            continue
        lo, hi = joint_limits(j)
        if j.name in fixed_joints:
            val, source = float(fixed_joints[j.name]), "fixed_joints"
        elif j.name in state:
            val, source = state[j.name], f"group_state {fixed_state!r}"
        else:
            val, source = float(np.clip(0.0, lo, hi)), ""
        if source and not lo - 1e-9 <= val <= hi + 1e-9:
            raise RobotError(f"{urdf_path}: {source}: joint {j.name!r} = {val} is outside its limits [{lo}, {hi}]")
        held[j.name] = val

    def follow(j: yourdfpy.Joint, depth: int = 0) -> float:
        if j.mimic is None:
            return held[j.name]
        leader = by_name.get(j.mimic.joint)
        if leader is None or depth > len(joints):
            raise RobotError(f"{urdf_path}: joint {j.name!r} mimics {j.mimic.joint!r}, "
                             f"{'not a joint of this URDF' if leader is None else 'a loop of mimic joints'}")
        if leader.name in chain_joints:
            raise RobotError(f"{urdf_path}: joint {j.name!r} off the chain mimics {leader.name!r}, a joint on the "
                             f"chain to the tool link; slrs cannot hold a joint that moves with the arm")
        mult = 1.0 if j.mimic.multiplier is None else float(j.mimic.multiplier)
        offset = 0.0 if j.mimic.offset is None else float(j.mimic.offset)
        return mult * follow(leader, depth + 1) + offset

    for j in off:
        if j.mimic is not None:
            val = follow(j)
            if j.name in fixed_joints and abs(fixed_joints[j.name] - val) > 1e-9:
                raise RobotError(f"{urdf_path}: fixed_joints: {j.name!r} mimics {j.mimic.joint!r} and is at {val} "
                                 f"with it; give the value of {j.mimic.joint!r} instead (value {fixed_joints[j.name]})")
            held[j.name] = val
    return {j.name: held[j.name] for j in off}


def kinematic_chain(urdf_path: Path, tool_link: str, parent_of: dict[str, yourdfpy.Joint]) -> list[str]:
    """The links from the root down to `tool_link`; a kinematic loop is an error naming a joint on it."""
    chain = [tool_link]
    seen = {tool_link}
    while chain[-1] in parent_of:
        j = parent_of[chain[-1]]
        if j.parent in seen:
            raise RobotError(f"{urdf_path}: kinematic loop: joint {j.name!r} makes {j.parent!r} its own descendant")
        seen.add(j.parent)
        chain.append(j.parent)
    chain.reverse()
    return chain


def _srdf_root(srdf: Path) -> ET.Element:
    try:
        root = ET.parse(srdf).getroot()
    except ET.ParseError as e:
        raise RobotError(f"{srdf}: not valid XML ({e})") from None
    if root.tag != "robot":
        raise RobotError(f"{srdf}: the root element is <{root.tag}>, not <robot>")
    return root


def srdf_disabled_pairs(urdf_path: Path) -> set[frozenset[str]]:
    """Link pairs a sibling `.srdf` file declares never to collide (empty if none)."""
    srdf = Path(urdf_path).with_suffix(".srdf")
    if not srdf.is_file():
        return set()
    root = _srdf_root(srdf)
    pairs = set()
    for d in root.findall("disable_collisions"):
        a, b = d.get("link1"), d.get("link2")
        if not a or not b:
            raise RobotError(f"{srdf}: <disable_collisions> needs link1 and link2 (got {a!r} and {b!r})")
        pairs.add(frozenset((a, b)))
    return pairs


def srdf_digest(urdf_path: Path) -> str:
    """Hash of the `.srdf` file beside a URDF ("" without one): what the build trusts it to say is part of keys."""
    srdf = Path(urdf_path).with_suffix(".srdf")
    return hashlib.sha256(srdf.read_bytes()).hexdigest() if srdf.is_file() else ""
