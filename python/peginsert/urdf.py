"""URDF import: a :class:`~peginsert.Scara` from a robot description (extra ``peginsert[urdf]``).

:func:`robot_from_urdf` reads a URDF with yourdfpy, checks that its chain is a SCARA and takes
the planar model's kinematics, mass properties and joint limits from it; the servo gains, which
URDF has no place for, come from a second file (or mapping). docs/method.md, "URDF import",
gives the conventions and tolerances.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from os import PathLike, fspath
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peginsert._toml import read_toml
from peginsert.errors import ConfigError, ParameterError
from peginsert.files import check_input_file
from peginsert.robot import ROBOT_FIELDS, Scara, shaped_value

__all__ = [
    "AXIS_TOLERANCE",
    "COM_TOLERANCE",
    "COM_TOLERANCE_RELATIVE",
    "MAX_URDF_BYTES",
    "SERVO_FIELDS",
    "robot_from_urdf",
]

#: A joint axis is vertical when the sine of its angle to the base z axis is at most this (a
#: rounded rpy such as 1.5708 passes; 1e-3 rad of tilt does not matter to the planar model).
AXIS_TOLERANCE = 1e-3
#: A centre of mass may lie this far (m) off its link's line (off the wrist axis for the wrist
#: and quill bodies) ...
COM_TOLERANCE = 0.005
#: ... and no more than this fraction of the link's length (the smaller of the two applies).
COM_TOLERANCE_RELATIVE = 0.05

#: Keys of the servo file: what the URDF cannot give. The first two are required.
SERVO_FIELDS: tuple[str, ...] = (
    "servo_stiffness",
    "servo_damping",
    "servo_integral",
    "coulomb_friction",
    "viscous_friction",
    "friction_velocity",
    "quill_stiffness",
    "quill_damping",
    "quill_full_speed",
    "quill_acceleration",
)
_MOVABLE = ("revolute", "continuous", "prismatic")
_F64 = NDArray[np.float64]


def robot_from_urdf(
    path: str | PathLike[str],
    servo: str | PathLike[str] | Mapping[str, Any],
    *,
    name: str | None = None,
) -> Scara:
    """A planar SCARA model from a URDF file and a servo file.

    Parameters
    ----------
    path
        The URDF. Meshes are not loaded (only the kinematics and ``<inertial>`` blocks are read).
    servo
        A TOML file (or a mapping) with ``servo_stiffness`` and ``servo_damping`` (3 values each,
        joint order theta1, theta2, theta4) and optionally ``servo_integral``,
        ``coulomb_friction``, ``viscous_friction``, ``friction_velocity``, ``quill_stiffness``,
        ``quill_damping``, ``quill_full_speed`` and ``quill_acceleration``: the keys and units of
        :class:`~peginsert.Scara`.
    name
        The robot's label; default the URDF's robot name.

    Notes
    -----
    What is read (all at the URDF's zero configuration, in the frame of its root link, "the
    base"; fixed joints merge a link into its parent's body):

    - **The chain.** From the base, the movable joints must form one chain of three revolute
      (or continuous) joints and one prismatic joint, in the order R R R P or R R P R, every axis
      parallel to the base z axis (either sign). The first two revolute joints are the shoulder
      and the elbow, the third the wrist roll.
    - **Link lengths** ``a1``, ``a2``: the horizontal distances shoulder axis to elbow axis and
      elbow axis to wrist axis.
    - **Link 1 and link 2** (the bodies moved by the shoulder and by the elbow): mass ``m``,
      COM distance ``r`` (the COM's horizontal offset from the joint's axis, projected on the line
      to the next axis) and ``I``, the inertia about the vertical axis through the COM as the
      model defines it, plus ``m h^2`` for a COM at ``h`` off the link line (parallel-axis
      theorem: the link's inertia about its joint stays exact). ``h`` may not exceed
      :data:`COM_TOLERANCE` nor :data:`COM_TOLERANCE_RELATIVE` of the link's length, and the COM
      may not lie behind the joint (``r < 0``) by more than that.
    - **The wrist bodies** (every link beyond the elbow's body): their total mass is ``m4``, the
      mass on the wrist axis (quill, gripper and any payload the URDF includes; add the peg's
      mass to the URDF if it matters). The bodies turned by the wrist joint give ``I4``, their
      inertia about the wrist axis (parallel-axis theorem from each COM). In the R R P R order
      the quill body between the prismatic and the wrist joint turns with link 2: its spin
      inertia about its COM is added to ``I2`` (its mass, at the wrist axis, is in ``m4``). Each
      wrist body's COM must lie on the wrist axis within the tolerance above (of ``a2``).
    - **The quill mass**: the total mass beyond the prismatic joint (what the quill servo moves).
    - **Joint limits**: the revolute joints' ``<limit lower upper>``, in the model's convention
      (angles counter-clockwise seen from above, ``theta2 = 0`` with the elbow straight): a
      joint whose axis points down has its limits negated, and an arm that is not straight at the
      URDF's zero has the offset added. A continuous joint gets (-pi, pi).
    - **The quill's full speed**: the prismatic joint's ``<limit velocity>`` (m/s; ``0`` or none
      given: the Adept One's), unless the servo file gives ``quill_full_speed``; a negative or
      non-finite velocity on any joint is refused. The prismatic stroke, the revolute joints' velocity
      limits and every effort limit are not used (the model has no place for them).

    A vertical offset between joints or COMs does not matter to the planar model; neither do the
    inertia tensor's products ``ixz``, ``iyz`` (moments the bearings take).

    Raises
    ------
    ConfigError
        Naming the URDF (or servo) file and what was found: a chain that is not a SCARA, a tilted
        axis, a COM the planar model cannot represent, a missing ``<inertial>``, ``<mass>`` or
        ``<inertia>``, a missing revolute ``<limit>``, or a servo key unknown, missing or of the
        wrong shape; also when yourdfpy is not installed (``pip install "peginsert[urdf]"``).
    ParameterError
        A derived or servo value outside the model's physical range, naming its source file.
    """
    source = fspath(path)
    gains, servo_source = _read_servo(servo)
    model = _read_urdf(Path(source), source)
    derived = model.parameters() | gains  # the servo file's quill_full_speed, if any, wins
    try:
        return Scara(**derived, name=name if name is not None else model.name)
    except ParameterError as e:
        key = e.field.split("[")[0]
        where = servo_source if key in gains else source
        field_name = e.field if key in gains else f"{e.field} (from the URDF)"
        raise type(e)(field_name, e.value, e.allowed, where) from None


def robot_from_scenario_table(value: Mapping[str, Any], source: str | None, base: Path | None) -> Scara:
    """A scenario's ``robot = { urdf = "arm.urdf", servo = "gains.toml" }`` (paths relative to
    the scenario file; ``servo`` may be an inline table; optional ``name``)."""
    unknown = sorted(set(value) - {"urdf", "servo", "name"})
    if unknown:
        raise ConfigError(
            f"robot.{unknown[0]}", value[unknown[0]], "with robot.urdf, only the keys urdf, servo and name", source
        )
    if "servo" not in value:
        raise ConfigError(
            "robot.servo", None, 'a servo file beside robot.urdf: servo = "gains.toml" (URDF has no gains)', source
        )
    name = value.get("name")
    if name is not None and not isinstance(name, str):
        raise ConfigError("robot.name", name, "a string", source)

    def resolve(key: str) -> Path:
        given = value[key]
        if not isinstance(given, str):
            raise ConfigError(f"robot.{key}", given, "a file path (string)", source)
        p = Path(given)
        if base is not None and not p.is_absolute():
            p = base / p
        try:
            check_input_file(f"robot.{key}", p)
        except ParameterError as e:  # missing, a FIFO, a device, a directory: said as such
            raise ConfigError(f"robot.{key}", given, f"{e.allowed} (looked for {p})", source) from None
        return p

    urdf = resolve("urdf")
    servo_value = value["servo"]
    servo: Path | Mapping[str, Any] = servo_value if isinstance(servo_value, Mapping) else resolve("servo")
    return robot_from_urdf(urdf, servo, name=name)


def _read_servo(servo: str | PathLike[str] | Mapping[str, Any]) -> tuple[dict[str, Any], str | None]:
    if isinstance(servo, Mapping):
        data, source = servo, None
    else:
        data, source = read_toml(servo, "servo")
    if not isinstance(data, Mapping):
        raise ConfigError("servo", data, "a table of servo gains", source)
    unknown = sorted(set(data) - set(SERVO_FIELDS))
    if unknown:
        key = unknown[0]
        hint = " (the URDF gives it)" if key in ROBOT_FIELDS else ""
        raise ConfigError(key, data[key], f"one of {', '.join(SERVO_FIELDS)}{hint}", source)
    for key in SERVO_FIELDS[:2]:
        if key not in data:
            raise ConfigError(key, None, "a value (this key is required: URDF has no servo gains)", source)
    return {k: shaped_value(k, v, ROBOT_FIELDS[k], source) for k, v in data.items()}, source


@dataclass(eq=False)
class _Body:
    """Links rigidly joined (by fixed joints) after one movable joint: mass, COM, zz inertia
    about the COM, in the base frame at the zero configuration."""

    links: list[str] = field(default_factory=list)
    mass: float = 0.0
    moment: _F64 = field(default_factory=lambda: np.zeros(3))  # sum m c
    parts: list[tuple[float, _F64, float]] = field(default_factory=list)  # (m, c, Izz at COM)

    def com(self) -> _F64:
        return self.moment / self.mass

    def izz_about(self, point: _F64) -> float:
        """Inertia about the vertical axis through ``point`` (parallel-axis theorem)."""
        return sum(izz + m * float(np.sum((c[:2] - point[:2]) ** 2)) for m, c, izz in self.parts)


@dataclass(eq=False)
class _Joint:
    name: str
    kind: str
    origin: _F64  # position in the base frame
    axis: _F64  # unit axis in the base frame
    limits: tuple[float, float] | None
    velocity: float | None  # the <limit velocity> (m/s or rad/s), if given and > 0
    body: _Body  # the links this joint moves (with their fixed children)
    parent_body: _Body


@dataclass
class _Model:
    source: str
    name: str
    joints: list[_Joint]

    def fail(self, what: str, found: object, expected: str) -> ConfigError:
        return ConfigError(what, found, expected, self.source)

    def parameters(self) -> dict[str, Any]:
        kinds = "".join("P" if j.kind == "prismatic" else "R" for j in self.joints)
        if kinds not in ("RRRP", "RRPR"):
            found = ", ".join(f"{j.name!r} ({j.kind})" for j in self.joints) or "none"
            n_rev = kinds.count("R")
            raise self.fail(
                "joints",
                f"{n_rev} revolute and {len(kinds) - n_rev} prismatic: {found}",
                "a SCARA chain from the base: 3 revolute joints and 1 prismatic, in the order "
                "revolute, revolute, revolute, prismatic or revolute, revolute, prismatic, revolute",
            )
        for j in self.joints:
            sin = math.hypot(j.axis[0], j.axis[1])
            if sin > AXIS_TOLERANCE:
                axis = "(" + ", ".join(f"{v:.6g}" for v in j.axis) + ")"
                what = "revolute" if j.kind != "prismatic" else "prismatic"
                raise self.fail(
                    f"joint {j.name!r} axis",
                    axis,
                    f"a vertical axis: this {what} joint's axis, in the base frame, is "
                    f"{math.degrees(math.asin(min(sin, 1.0))):.3g} deg from z, not vertical; a "
                    "SCARA's revolute and prismatic axes are parallel to the base z axis",
                )
        revolute = [j for j in self.joints if j.kind != "prismatic"]
        prismatic = next(j for j in self.joints if j.kind == "prismatic")
        shoulder, elbow, wrist = revolute
        u1, a1 = _horizontal(elbow.origin - shoulder.origin)
        u2, a2 = _horizontal(wrist.origin - elbow.origin)
        link1, link2 = shoulder.body, elbow.body
        for j, a in ((shoulder, a1), (elbow, a2)):
            if a < 1e-9:
                nxt = elbow if j is shoulder else wrist
                raise self.fail(
                    f"joint {nxt.name!r} origin",
                    f"on the axis of joint {j.name!r}",
                    "a link length > 0: the horizontal distance between successive revolute axes",
                )
        m1, r1, i1 = self._link(shoulder, link1, u1, a1)
        m2, r2, i2 = self._link(elbow, link2, u2, a2)
        # The wrist bodies: everything beyond the elbow's body.
        distal = [j.body for j in self.joints[2:]]
        for b in distal:
            if b.mass > 0.0:
                self._on_axis(wrist, b, a2)
        m4 = sum(b.mass for b in distal)
        if not m4 > 0.0:
            links = ", ".join(repr(n) for b in distal for n in b.links)
            raise self.fail(
                f"links {links}", "no mass", "an <inertial> with a <mass> > 0 on the wrist and quill links (m4)"
            )
        after_wrist = self.joints[self.joints.index(wrist) :]
        i4 = sum(j.body.izz_about(wrist.origin) for j in after_wrist if j.body.mass > 0.0)
        if prismatic is self.joints[2]:  # R R P R: the quill body turns with link 2
            quill = prismatic.body
            i2 += sum(izz for _, _, izz in quill.parts)
        quill_mass = sum(j.body.mass for j in self.joints[self.joints.index(prismatic) :])
        # Joint angles in the model's convention: counter-clockwise from above, theta1 from the
        # base x axis to link 1, theta2 from link 1 to link 2 (0: straight), theta4 from the
        # URDF's wrist zero.
        phi1 = math.atan2(u1[1], u1[0])
        phi2 = _wrap(math.atan2(u2[1], u2[0]) - phi1)
        limits = (
            self._limits(shoulder, phi1),
            self._limits(elbow, phi2),
            self._limits(wrist, 0.0),
        )
        quill_speed = {} if prismatic.velocity is None else {"quill_full_speed": prismatic.velocity}
        return {
            "link_lengths": (a1, a2),
            "masses": (m1, m2, m4),
            "com_distances": (r1, r2),
            "inertias": (i1, i2, i4),
            "joint_limits": limits,
            "quill_mass": quill_mass,
        } | quill_speed

    def _link(self, joint: _Joint, body: _Body, u: _F64, length: float) -> tuple[float, float, float]:
        links = ", ".join(repr(n) for n in body.links)
        if not body.mass > 0.0:
            raise self.fail(
                f"link {links} (moved by joint {joint.name!r})",
                "no <inertial> mass",
                "an <inertial> block with <mass> > 0, its <origin> (the centre of mass) and <inertia>",
            )
        c = body.com()
        d = (c - joint.origin)[:2]
        r = float(d @ u[:2])
        h = abs(float(d[0] * u[1] - d[1] * u[0]))
        tol = min(COM_TOLERANCE, COM_TOLERANCE_RELATIVE * length)
        if h > tol or r < -tol:
            where = f"{h * 1e3:.4g} mm off the link line" if h > tol else f"{-r * 1e3:.4g} mm behind the joint axis"
            raise self.fail(
                f"link {links} centre of mass",
                where,
                f"within {tol * 1e3:.3g} mm of the line from joint {joint.name!r}'s axis to the next "
                "axis, and not behind the joint: the planar model puts each link's centre of mass "
                f"on its line (tolerance: the smaller of {COM_TOLERANCE * 1e3:g} mm and "
                f"{COM_TOLERANCE_RELATIVE:.0%} of the link length)",
            )
        # The inertia about the COM's foot on the link line: exact about the joint axis.
        foot = joint.origin[:2] + max(r, 0.0) * u[:2]
        return body.mass, max(r, 0.0), body.izz_about(np.array([foot[0], foot[1], 0.0]))

    def _on_axis(self, wrist: _Joint, body: _Body, a2: float) -> None:
        h = float(np.hypot(*(body.com() - wrist.origin)[:2]))
        tol = min(COM_TOLERANCE, COM_TOLERANCE_RELATIVE * a2)
        if h > tol:
            links = ", ".join(repr(n) for n in body.links)
            raise self.fail(
                f"link {links} centre of mass",
                f"{h * 1e3:.4g} mm off the wrist axis",
                f"within {tol * 1e3:.3g} mm of the axis of joint {wrist.name!r}: the planar model "
                "puts the wrist and quill mass on the wrist axis",
            )

    def _limits(self, joint: _Joint, offset: float) -> tuple[float, float]:
        sign = 1.0 if joint.axis[2] > 0.0 else -1.0
        if joint.kind == "continuous":
            return (-math.pi, math.pi)
        if joint.limits is None:
            raise self.fail(
                f"joint {joint.name!r} limit", None, "a <limit lower=... upper=...> (rad) on a revolute joint"
            )
        lo, hi = joint.limits
        lo, hi = (lo, hi) if sign > 0 else (-hi, -lo)
        return (lo + offset, hi + offset)


#: The largest URDF read (bytes): a description of a few links, not a mesh.
MAX_URDF_BYTES = 16 * 2**20

#: The elements of a URDF whose attributes the import reads, with the attributes each must
#: have: checked on the parsed file (naming its line) before yourdfpy reads it.
_REQUIRED: dict[str, tuple[str, ...]] = {
    "robot/link": ("name",),
    "robot/joint": ("name", "type"),
    "robot/joint/parent": ("link",),
    "robot/joint/child": ("link",),
    "robot/link/inertial/mass": ("value",),
}


_XYZ_RPY = {"xyz": 3, "rpy": 3}
#: The numeric attributes the import reads, with how many numbers each holds.
_NUMBERS: dict[str, dict[str, int]] = {
    "joint/origin": _XYZ_RPY,
    "link/inertial/origin": _XYZ_RPY,
    "joint/axis": {"xyz": 3},
    "joint/limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "link/inertial/mass": {"value": 1},
    "link/inertial/inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
}


def _numbers(text: str, count: int) -> bool:
    """Whether ``text`` is ``count`` finite numbers separated by white space."""
    words = text.split()
    try:
        return len(words) == count and all(math.isfinite(float(w)) for w in words)
    except ValueError:
        return False


def _strict_xml(path: Path, source: str) -> bytes:
    """The URDF at ``path`` parsed strictly (lxml, no recovery, no DTD, no entities, no network)
    and checked for what the import reads: a ``<robot>`` root, named links and joints, each
    joint's type, parent and child. ``ConfigError`` naming the line otherwise; yourdfpy's own
    parser would recover a broken file into a partial robot (a truncated file read as a
    two-joint arm). Returns the document's bytes for yourdfpy."""
    from lxml import etree  # type: ignore[import-untyped, unused-ignore]  # yourdfpy's dependency

    with open(check_input_file("urdf", path), "rb") as f:
        data = f.read(MAX_URDF_BYTES + 1)
    if len(data) > MAX_URDF_BYTES:
        raise ConfigError("urdf", f"more than {MAX_URDF_BYTES} bytes", "a URDF of at most 16 MiB", source)
    parser = etree.XMLParser(
        recover=False, resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False, remove_comments=True
    )
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as e:
        line, column = e.position
        raise ConfigError(
            f"line {line}, column {column}", str(e.msg).split(", line")[0], "well-formed XML (a URDF)", source
        ) from None
    tree = root.getroottree()
    if tree.docinfo.doctype or tree.docinfo.internalDTD is not None:
        raise ConfigError(
            "urdf", tree.docinfo.doctype or "<!DOCTYPE>", "a URDF without a DOCTYPE (no entities)", source
        )
    if root.tag != "robot":
        raise ConfigError(f"line {root.sourceline}", f"<{root.tag}>", "a <robot> root element", source)
    for where, names in _REQUIRED.items():
        for element in root.iterfind("/".join(where.split("/")[1:])):
            for attribute in names:
                if not element.get(attribute):
                    raise ConfigError(
                        f"line {element.sourceline}",
                        f"<{element.tag}> without {attribute}",
                        f'a <{element.tag}> with its {attribute}="..." attribute',
                        source,
                    )
    for where, attributes in _NUMBERS.items():
        for element in root.iterfind(where):
            for attribute, count in attributes.items():
                text = element.get(attribute)
                if text is not None and not _numbers(text, count):
                    raise ConfigError(
                        f"line {element.sourceline}",
                        f'<{element.tag} {attribute}="{text}">',
                        f"{attribute} as {'a finite number' if count == 1 else f'{count} finite numbers'}",
                        source,
                    )
    for joint in root.iterfind("joint"):
        for end in ("parent", "child"):
            if joint.find(end) is None:
                raise ConfigError(
                    f"line {joint.sourceline}",
                    f"joint {joint.get('name')!r} without <{end}>",
                    f'a <{end} link="..."/> in every joint',
                    source,
                )
    data = etree.tostring(root)
    return bytes(data)


def _read_urdf(path: Path, source: str) -> _Model:
    try:
        import yourdfpy  # type: ignore[import-untyped, unused-ignore]
    except ImportError:
        raise ConfigError(
            "urdf", source, 'yourdfpy installed, for URDF import: pip install "peginsert[urdf]"'
        ) from None
    xml = _strict_xml(path, source)
    try:
        urdf = yourdfpy.URDF.load(
            io.BytesIO(xml),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as e:  # lxml, or a malformed element yourdfpy trips on
        raise ConfigError("urdf", f"{type(e).__name__}: {e}", "a well-formed URDF", source) from None
    robot = urdf.robot
    if robot is None or not robot.links:
        raise ConfigError("urdf", "no <link>", "a URDF <robot> with links and joints", source)

    def fail(what: str, found: object, expected: str) -> ConfigError:
        return ConfigError(what, found, expected, source)

    links = {link.name: link for link in robot.links}
    children: dict[str, list[Any]] = {}
    parent_of: dict[str, str] = {}
    for j in robot.joints:
        if j.parent not in links or j.child not in links:
            missing = j.parent if j.parent not in links else j.child
            raise fail(f"joint {j.name!r}", f"link {missing!r}", "parent and child links defined in the file")
        if j.child in parent_of:
            raise fail(f"link {j.child!r}", "the child of two joints", "a tree: one parent joint per link")
        parent_of[j.child] = j.name
        children.setdefault(j.parent, []).append(j)
    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        raise fail("links", f"{len(roots)} root links ({', '.join(map(repr, roots))})", "one root link (the base)")

    joints: list[_Joint] = []
    base_body = _Body()
    # Depth-first from the base: each link's pose at the zero configuration and its body.
    stack: list[tuple[str, _F64, _Body, _Joint | None]] = [(roots[0], np.eye(4), base_body, None)]
    while stack:
        name, pose, body, owner = stack.pop()
        link = links[name]
        body.links.append(name)
        if owner is not None:  # the base's mass is not part of the arm
            _add_inertial(link, pose, body, fail)
        for j in children.get(name, []):
            origin = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=np.float64)
            child_pose = pose @ origin
            if j.type == "fixed":
                stack.append((j.child, child_pose, body, owner))
            elif j.type in _MOVABLE:
                axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=np.float64)
                norm = float(np.linalg.norm(axis))
                if not norm > 0.0:
                    raise fail(f"joint {j.name!r} axis", tuple(axis), "a non-zero axis")
                limits = None
                if j.limit is not None and j.limit.lower is not None and j.limit.upper is not None:
                    limits = (float(j.limit.lower), float(j.limit.upper))
                velocity = None
                if j.limit is not None and j.limit.velocity is not None:
                    v = float(j.limit.velocity)
                    if not (math.isfinite(v) and v >= 0.0):
                        raise fail(
                            f"joint {j.name!r} limit velocity", v, ">= 0 and finite (m/s or rad/s; 0: not given)"
                        )
                    velocity = v if v > 0.0 else None
                joint = _Joint(
                    j.name,
                    j.type,
                    child_pose[:3, 3].copy(),
                    child_pose[:3, :3] @ axis / norm,
                    limits,
                    velocity,
                    _Body(),
                    body,
                )
                joints.append(joint)
                stack.append((j.child, child_pose, joint.body, joint))
            else:
                raise fail(
                    f"joint {j.name!r}", f"type {j.type!r}", "revolute, continuous, prismatic or fixed joints (a SCARA)"
                )
    # The chain: each movable joint's parent body is the previous joint's body, no branches.
    after: dict[int, list[_Joint]] = {}
    for jt in joints:
        after.setdefault(id(jt.parent_body), []).append(jt)
    for group in after.values():
        if len(group) > 1:
            names = ", ".join(repr(n) for n in group[0].parent_body.links)
            raise fail(
                f"link {names}",
                f"the parent of movable joints {', '.join(repr(jt.name) for jt in group)}",
                "a single chain of joints (a SCARA has no branches: remove a gripper's finger joints)",
            )
    ordered: list[_Joint] = []
    current = base_body
    while id(current) in after:
        ordered.append(after[id(current)][0])
        current = ordered[-1].body
    return _Model(source, str(robot.name or path.stem), ordered)


def _add_inertial(link: Any, pose: _F64, body: _Body, fail: Any) -> None:
    inertial = link.inertial
    if inertial is None:  # URDF's massless link (a frame such as tool0)
        return
    if inertial.mass is None or inertial.inertia is None:
        missing = "<mass>" if inertial.mass is None else "<inertia>"
        raise fail(f"link {link.name!r} inertial", f"no {missing}", "an <inertial> with <origin>, <mass> and <inertia>")
    mass = float(inertial.mass)
    if not (math.isfinite(mass) and mass >= 0.0):
        raise fail(f"link {link.name!r} mass", mass, "a finite mass >= 0 (kg)")
    origin = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, dtype=np.float64)
    frame = pose @ origin
    rot = frame[:3, :3]
    tensor = rot @ np.asarray(inertial.inertia, dtype=np.float64) @ rot.T
    izz = float(tensor[2, 2])
    if not (math.isfinite(izz) and izz >= 0.0):
        raise fail(f"link {link.name!r} inertia", izz, "a finite inertia about the vertical axis >= 0 (kg m^2)")
    com = frame[:3, 3].copy()
    body.mass += mass
    body.moment = body.moment + mass * com
    body.parts.append((mass, com, izz))


def _horizontal(v: _F64) -> tuple[_F64, float]:
    length = float(np.hypot(v[0], v[1]))
    u = np.array([v[0], v[1], 0.0]) / length if length > 0.0 else np.array([1.0, 0.0, 0.0])
    return u, length


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))
