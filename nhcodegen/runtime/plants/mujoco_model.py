"""A MuJoCo model of a generated robot, and how its joints map to the module's declarations.

The model comes from an MJCF or URDF file: the scenario's ``[plant] model``, else the PLANT_MODEL the
robot ships in its generated folder. Joints are matched to the module's coordinates by name
(Q_NAMES); every coordinate must be a 1-dof joint (slide or hinge) of the model, other joints (a
chassis's height) are free. Inputs map to actuators named after TAU_NAMES or, without those, to the
joint each input drives, read from the module's own B_bar = S^T B and S (an input that acts on one
coordinate j has B_bar's column proportional to S's row j). Wheels are the geoms of the bodies that
carry a driven or rolling joint among Q_NAMES, or a hinge of their own below such a body (a trailer's
wheel); every other colliding geom (a caster merged as passive) is made frictionless. Contact settings
of the ``[plant]`` table apply to every geom.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.generated_modules import generated_dir


def model_file(m, model: str | None, base_dir: Path, src: str) -> Path:
    """The MJCF/URDF file of the plant: ``model`` relative to ``base_dir``, else the module's PLANT_MODEL."""
    where = f"scenario {src}"
    if model is not None:
        path = Path(model) if Path(model).is_absolute() else Path(base_dir) / model
        if not path.is_file():
            raise ScenarioError(f"{where}: key 'plant.model': no such file {path}")
        return path
    shipped = getattr(m, "PLANT_MODEL", "")
    if not shipped:
        raise ScenarioError(f"{where}: [plant] kind = \"mujoco\" needs 'plant.model' (an MJCF .xml or URDF .urdf "
                            f"file): '{m.ROBOT}' ships no model (Robot(plant_model=...))")
    path = generated_dir(m.ROBOT) / shipped
    if not path.is_file():
        raise ScenarioError(f"{where}: '{m.ROBOT}' declares the plant model {shipped}, missing from {path.parent} "
                            f"(run `nhcodegen derive {m.ROBOT_NAME}`)")
    return path


def load_model(path: Path, m, src: str):
    """The compiled MjModel of an MJCF or URDF file (a ground plane added where there is none; a URDF
    given the planar base MuJoCo's import lacks, see ``_planar_base``)."""
    import mujoco

    try:
        spec = mujoco.MjSpec.from_file(str(path))
        if path.suffix == ".urdf":
            _planar_base(spec, m, path, src)
        if not any(g.type == mujoco.mjtGeom.mjGEOM_PLANE for g in spec.worldbody.geoms):
            spec.worldbody.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1])
        mj = spec.compile()
        if path.suffix == ".urdf":
            mj = _on_the_ground(spec, mj, m)
        return mj
    except (ValueError, mujoco.FatalError) as exc:  # MuJoCo's parse and compile errors
        text = "; ".join(line.strip() for line in str(exc).strip().splitlines() if line.strip()) or type(exc).__name__
        hint = (" (MuJoCo does not resolve package:// paths: write the mesh paths relative to the URDF, or give "
                "[plant] model an MJCF file)" if "package:/" in text else "")
        raise ScenarioError(f"scenario {src}: plant model {path.name}: {text}{hint}") from None


def _planar_base(spec, m, path: Path, src: str) -> None:
    """A URDF's root link on a planar base: MuJoCo's URDF import fuses a root link without a joint into
    the world, so the root keeps its own body and gets slides along x and y named after the module's
    pose (POSE_NAMES), a free height (``base_z``) and a hinge about the vertical (the heading). Links
    without an <inertial> stay massless (not MuJoCo's density-from-geometry), the root link's own
    collision geometry is switched off (the robot stands on its wheels and casters), and the collision
    geometry of every wheel (a link on a hinge joint among Q_NAMES) becomes a sphere of its radius."""
    import mujoco

    spec.compiler.fusestatic = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    roots = list(spec.worldbody.bodies)
    pose = tuple(getattr(m, "POSE_NAMES", ()))
    if len(roots) != 1 or len(pose) != 3:
        why = "one root link" if len(roots) != 1 else f"the module's POSE_NAMES (x, y, heading), which {m.ROBOT} lacks"
        raise ScenarioError(f"scenario {src}: plant model {path.name}: a URDF plant needs {why}")
    root = roots[0]
    if not list(root.joints):
        slide, hinge = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
        for name, kind, axis in ((pose[0], slide, [1, 0, 0]), (pose[1], slide, [0, 1, 0]),
                                 ("base_z", slide, [0, 0, 1]), (pose[2], hinge, [0, 0, 1])):
            root.add_joint(name=name, type=kind, axis=axis)
    for g in root.geoms:
        g.contype = g.conaffinity = 0
    for body in [root, *_descendants(root)]:  # names for the geoms (the slip report's keys)
        for k, g in enumerate(body.geoms):
            g.name = g.name or (body.name if k == 0 else f"{body.name}_{k}")
    radii = _driven_radii(m)
    mj = spec.compile()  # the model as it stands: which hinges are axles, and which of those are wheels
    horizontal = _level_hinges(mj)
    wheels = {mj.joint(j).name for _, j in wheel_joints(mj, m)}
    for body in _descendants(root):  # the model has no joint limits: a URDF revolute's are dropped
        for j in body.joints:
            if j.type == mujoco.mjtJoint.mjJNT_HINGE and (j.name in m.Q_NAMES or j.name in horizontal):
                j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    for body in _descendants(root):
        joint = next((j for j in body.joints if j.name in wheels), None)
        if joint is None:
            continue
        for g in body.geoms:
            if g.type == mujoco.mjtGeom.mjGEOM_SPHERE or not g.contype | g.conaffinity:
                continue
            if g.type == mujoco.mjtGeom.mjGEOM_CYLINDER:
                radius = g.size[0]
            elif joint.name in radii:  # a mesh (or box) wheel: the radius the description was derived with
                radius = radii[joint.name]
            else:
                raise ScenarioError(f"scenario {src}: plant model {path.name}: the collision geometry of wheel "
                                    f"'{body.name}' is a {_geom_kind(g)}, and the module gives no radius for joint "
                                    f"'{joint.name}'; give that link a cylinder or sphere collision")
            g.type = mujoco.mjtGeom.mjGEOM_SPHERE
            g.meshname = ""  # else MuJoCo sizes the sphere from the mesh, not from the radius
            g.size = [radius, 0, 0]
            g.pos = [0, 0, 0]
            g.quat = [1, 0, 0, 0]


def _geom_kind(g) -> str:
    import mujoco

    return {int(mujoco.mjtGeom.mjGEOM_MESH): "mesh", int(mujoco.mjtGeom.mjGEOM_BOX): "box",
            int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule"}.get(int(g.type), "shape other than a cylinder")


def _driven_radii(m) -> dict[str, float]:
    """Each driven wheel's radius by joint name, as the description has it: a URDF robot's r_<joint>, or the
    radius DRAWING gives the k-th driven wheel (the coordinates after the pose, in TAU_NAMES order)."""
    defaults = dict(getattr(m, "PHYSICAL_DEFAULTS", {}))
    wheels = list(dict(getattr(m, "DRAWING", {}) or {}).get("wheels", ()))
    names = [c for c in m.Q_NAMES if c not in set(getattr(m, "POSE_NAMES", ()))][: len(m.TAU_NAMES)]
    out = {}
    for k, c in enumerate(names):
        if f"r_{c}" in defaults:
            out[c] = float(defaults[f"r_{c}"])
        elif k < len(wheels) and len(wheels) == len(names) and len(wheels[k]) > 2:
            r = wheels[k][2]  # a number, or the name of a parameter
            r = defaults.get(r) if isinstance(r, str) else r
            if isinstance(r, int | float) and r > 0:
                out[c] = float(r)
    return out


def _level_hinges(mj) -> set[str]:
    """The names of the hinge joints whose axis is horizontal at q = 0: axles, not a trailer's or a
    swivel's vertical hinge."""
    import mujoco

    d = mujoco.MjData(mj)
    mujoco.mj_forward(mj, d)
    hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
    return {mj.joint(j).name for j in range(mj.njnt) if int(mj.jnt_type[j]) == hinge and abs(d.xaxis[j][2]) < 0.5}


def wheel_joints(mj, m) -> list[tuple[str, int]]:
    """(name, joint id) of every wheel's axle: a horizontal hinge among Q_NAMES (a driven wheel; in Q_NAMES
    order), then one no coordinate names below a body on a vertical hinge among Q_NAMES (a trailer's or a
    swivelling caster's wheel: the description lets it roll without sliding along its axle). A caster the
    description took as passive hangs on the root body: it is no wheel, and keeps no friction."""
    import mujoco

    names = [mj.joint(j).name for j in range(mj.njnt)]
    level = _level_hinges(mj)
    hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
    pose = set(getattr(m, "POSE_NAMES", ()))
    driven = [(c, names.index(c)) for c in m.Q_NAMES if c not in pose and c in level and c in names]
    articulated = {int(mj.jnt_bodyid[j]) for j in range(mj.njnt) if int(mj.jnt_type[j]) == hinge
                   and names[j] in m.Q_NAMES and names[j] not in pose and names[j] not in level}
    free = []
    for j in range(mj.njnt):
        if names[j] in m.Q_NAMES or names[j] not in level:
            continue
        b = int(mj.jnt_bodyid[j])
        while b > 0 and b not in articulated:
            b = int(mj.body_parentid[b])
        if b > 0 and int(mj.jnt_bodyid[j]) != b:  # an articulated body above it (not its own)
            free.append((names[j], j))
    return [*driven, *free]


def _descendants(body) -> list:
    out = []
    for b in body.bodies:
        out += [b, *_descendants(b)]
    return out


def _on_the_ground(spec, mj, m):
    """The URDF robot raised (or lowered) so that its wheels touch the ground, its casters' spheres moved
    to touch it too (a caster lower than the wheels would lift them off: the base cannot pitch)."""
    import mujoco

    d = mujoco.MjData(mj)
    mujoco.mj_forward(mj, d)
    sphere = int(mujoco.mjtGeom.mjGEOM_SPHERE)
    wheel_bodies = {mj.jnt_bodyid[j] for j in range(mj.njnt) if mj.joint(j).name in m.Q_NAMES
                    and int(mj.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)}
    spheres = [g for g in range(mj.ngeom) if int(mj.geom_type[g]) == sphere and mj.geom_contype[g] | mj.geom_conaffinity[g]]
    wheels = [g for g in spheres if mj.geom_bodyid[g] in wheel_bodies]
    if not wheels:
        return mj
    bottom = min(d.geom_xpos[g][2] - mj.geom_size[g][0] for g in wheels)
    root = next(iter(spec.worldbody.bodies))
    root.pos = [root.pos[0], root.pos[1], root.pos[2] - bottom]
    for g in spheres:
        if g in wheels:
            continue
        gap = d.geom_xpos[g][2] - mj.geom_size[g][0] - bottom  # > 0: above the wheels' contact plane
        geom = next((x for x in spec.geoms if x.name == mj.geom(g).name), None)
        if geom is not None and abs(gap) > 1e-9:
            geom.pos = [geom.pos[0], geom.pos[1], geom.pos[2] - gap]  # body and world z are parallel here
    return spec.compile()


@dataclass
class Mapping:
    """Where the module's q, nu and tau live in the MuJoCo model."""

    qpos: np.ndarray  # qpos address of each coordinate (Q_NAMES)
    qvel: np.ndarray  # qvel address of each coordinate
    joints: np.ndarray  # joint id of each coordinate
    actuators: np.ndarray | None  # actuator id of each input (TAU_NAMES), or None: applied joint forces
    tau_dofs: np.ndarray  # the dof each input drives (used without actuators)
    tau_gains: np.ndarray  # and its gain
    wheels: list[tuple[str, int, int]]  # (coordinate, joint id, geom id) of each wheel contact
    ground: int  # the ground plane's geom id


def joint_mapping(mj, m, physical: np.ndarray, src: str) -> Mapping:
    """The Mapping of the module ``m`` onto the MjModel ``mj``, or a ScenarioError naming what is missing."""
    import mujoco

    where = f"scenario {src}: plant model"
    names = [mj.joint(j).name for j in range(mj.njnt)]
    joints = []
    for c in m.Q_NAMES:
        if c not in names:
            raise ScenarioError(f"{where} has no joint '{c}' (every coordinate of {m.ROBOT}, {', '.join(m.Q_NAMES)}, "
                                f"must be a joint of that name; it has {', '.join(names) or 'none'})")
        j = names.index(c)
        if int(mj.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE)):
            raise ScenarioError(f"{where}: joint '{c}' must be a slide or hinge joint (one coordinate)")
        joints.append(j)
    jid = np.array(joints)
    acts = [mj.actuator(a).name for a in range(mj.nu)]
    actuators = None
    if all(t in acts for t in m.TAU_NAMES):
        actuators = np.array([acts.index(t) for t in m.TAU_NAMES])
    dofs, gains = _driven(m, physical, src) if actuators is None else ([], np.zeros(0))
    ground = next((g for g in range(mj.ngeom) if int(mj.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE)), -1)
    wheels = []
    for c, j in wheel_joints(mj, m):
        body = mj.jnt_bodyid[j]
        for g in range(mj.ngeom):
            if mj.geom_bodyid[g] == body and mj.geom_contype[g] | mj.geom_conaffinity[g]:
                wheels.append((c, j, g))
    return Mapping(mj.jnt_qposadr[jid].copy(), mj.jnt_dofadr[jid].copy(), jid, actuators,
                   np.array([mj.jnt_dofadr[jid[k]] for k in dofs], dtype=int), gains, wheels, ground)


def _driven(m, physical: np.ndarray, src: str) -> tuple[list[int], np.ndarray]:
    """For each input, the coordinate it drives and the gain: B_bar's column i = g S[j, :]^T (eq. 5),
    checked at two states."""
    rng = np.random.default_rng(0)
    out, gains = [], []
    checks = []
    for _ in range(2):
        q = rng.uniform(-1, 1, len(m.Q_NAMES))
        S = np.atleast_2d(m.S(q, physical))
        checks.append((S, np.atleast_2d(m.B_bar(q, physical))))
    for i, tau in enumerate(m.TAU_NAMES):
        found = None
        for j in range(len(m.Q_NAMES)):
            gs = []
            for S, Bb in checks:
                row, col = S[j, :], Bb[:, i]
                if np.linalg.norm(row) < 1e-12:
                    break
                g = float(row @ col / (row @ row))
                if np.linalg.norm(col - g * row) > 1e-9 * max(1.0, float(np.linalg.norm(col))):
                    break
                gs.append(g)
            else:
                if abs(gs[0] - gs[1]) <= 1e-9 * max(1.0, abs(gs[0])) and abs(gs[0]) > 1e-12:
                    found = (j, gs[0])
                    break
        if found is None:
            raise ScenarioError(f"scenario {src}: plant model: the input '{tau}' drives no single coordinate "
                                f"(B_bar's column is no multiple of a row of S); name an actuator '{tau}' in the model")
        out.append(found[0])
        gains.append(found[1])
    return out, np.array(gains)

