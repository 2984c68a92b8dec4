"""The URDF front end (nhcodegen/model/urdf.py) against independent forms: the hand-written
descriptions of the same robots (derive/diffdrive.py, derive/tractor_trailer.py), Pinocchio's CRBA and
Coriolis matrix projected with an S built here from the file's wheel geometry, and its errors."""

from __future__ import annotations

import re
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import sympy as sp
import urdf_files as uf
from conftest import ROOT
from urdf_files import read as read_urdf

from nhcodegen.cli import main
from nhcodegen.errors import ModelError
from nhcodegen.model import Robot
from nhcodegen.symbolic.derivation import derive

sys.path.insert(0, str(ROOT / "derive"))


def _at(D, robot, qv, nu):
    """M_bar, V_bar, G_bar and S of a derivation at (q, nu), numbers."""
    sub = {**robot.parameters, **dict(zip(robot.q.q, qv, strict=True)), **dict(zip(robot.nu, nu, strict=True))}
    S = np.array(D.S.xreplace(sub).evalf(), dtype=float)
    sub.update(dict(zip(robot.q.dq, S @ nu, strict=True)))

    def f(m):
        return np.array(sp.Matrix(m).xreplace(sub).evalf(), dtype=float)

    return f(D.M_bar), f(D.V_bar), f(D.G_bar), S


PAPER_NAMES = {"m_chassis": "m_c", "xc_chassis": "d", "I_chassis": "I_c", "r_wheel_joint": "r", "b_wheel_joint": "b",
               "m_wheel": "m_w", "Ia_wheel": "I_w", "Id_wheel": "I_m"}


def test_the_papers_urdf_derives_the_papers_robot(results, rng):
    Dd = results["diffdrive"].derivation  # the run's shared derivation of derive/diffdrive.py
    assert Dd.factored is None  # expanded, as the URDF's is here
    robot = Dd.robot
    ur = Robot.from_urdf(uf.PAPER, unknown=list(PAPER_NAMES))  # everything unknown, as derive/diffdrive.py
    assert {str(k): v for k, v in ur.parameters.items()} == {k: robot.parameters[sp.Symbol(v)]
                                                             for k, v in PAPER_NAMES.items()}
    Du = derive(ur, factor=False)
    rename = {sp.Symbol(k): sp.Symbol(v) for k, v in PAPER_NAMES.items()}
    assert list(Du.p) == list(Dd.p)
    for k in Dd.p:  # p of eqs. (52)-(53), the same expressions under the renaming
        assert sp.simplify(sp.sympify(Du.p[k]).xreplace(rename) - Dd.p[k]) == 0, k
    assert {k: sp.sympify(v).xreplace(rename) for k, v in Du.theta.items()} == Dd.theta
    for _ in range(5):
        qv, nu = rng.uniform(-3, 3, 5), rng.uniform(-2, 2, 2)
        for a, b in zip(_at(Du, ur, qv, nu), _at(Dd, robot, qv, nu), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)


def test_an_on_axle_trailer_derives_as_tractor_trailer(results, tmp_path, rng):
    path = tmp_path / "towing.urdf"
    path.write_text(uf.trailer())
    found = read_urdf(path)
    ur = found.robot
    assert [str(c) for c in ur.q.q] == ["x", "y", "phi", "right_wheel_joint", "left_wheel_joint", "hitch"]
    assert any("trailer_left_wheel" in n and "free" in n for n in found.notes)
    Dt = results["tractor_trailer"].derivation  # the run's shared derivation of derive/tractor_trailer.py
    assert Dt.factored is None  # expanded, as the URDF's is here
    tt, Du = Dt.robot, derive(ur, factor=False)
    for _ in range(5):
        qv, nu = rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 2)
        qv[5] = rng.uniform(-1.2, 1.2)  # the hitch angle, relative; tractor_trailer's phi_1 is absolute
        qt = qv.copy()
        qt[5] = qv[2] + qv[5]
        Mu, Vu, Gu, _ = _at(Du, ur, qv, nu)
        Mt, Vt, Gt, _ = _at(Dt, tt, qt, nu)
        np.testing.assert_allclose(Mu, Mt, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(Vu, Vt, rtol=1e-10, atol=1e-12)  # though the trailer's angle is relative here
        assert np.abs(Vu).max() > 1e-3  # the comparison can fail
        np.testing.assert_allclose(Gu, Gt, atol=1e-14)


def _exact(path, tmp_path):
    """The file with rpy="-1.57 0 0" written exactly (-pi/2), for the comparison to 1e-9."""
    out = tmp_path / f"exact_{path.name}"
    out.write_text(path.read_text().replace('rpy="-1.57 0 0"', 'rpy="-1.5707963267948966 0 0"'))
    return out


@pytest.mark.parametrize("which", ["paper", "cart", "fresh"])
def test_M_bar_and_V_bar_agree_with_pinocchio(which, tmp_path, rng):
    """Pinocchio's CRBA and Coriolis matrix of the unconstrained multibody (a planar root joint, velocities
    in the root's frame) projected with S from the rolling of each wheel, written here from the file."""
    pin = pytest.importorskip("pinocchio")
    if which == "fresh":  # a heavier offset chassis, two casters, a camera beside the centre line
        path = tmp_path / "fresh.urdf"
        path.write_text(uf.robot(
            uf.CHASSIS, uf.wheel("right", -0.25, rpy="-1.5707963267948966 0 0", axis="0 0 1"),
            uf.wheel("left", 0.25, rpy="-1.5707963267948966 0 0", axis="0 0 1"),
            uf.link("caster_a", uf.inertial(0.2, 1e-4, 1e-4, 1e-4), '<sphere radius="0.03"/>'),
            uf.joint("caster_a_joint", "fixed", "chassis", "caster_a", "0.3 0 -0.07"),
            uf.link("caster_b", uf.inertial(0.2, 1e-4, 1e-4, 1e-4), '<sphere radius="0.03"/>'),
            uf.joint("caster_b_joint", "fixed", "chassis", "caster_b", "-0.3 0 -0.07"),
            uf.link("camera", uf.inertial(0.3, 1e-3, 2e-3, 3e-3, xyz="0.02 0.01 0", rpy="0.3 0.2 0.1")),
            uf.joint("camera_joint", "fixed", "chassis", "camera", "0.2 0.1 0.2", rpy="0 0.4 0.5")))
    else:
        path = _exact(uf.PAPER if which == "paper" else uf.CART, tmp_path)
    ur = read_urdf(path).robot
    D = derive(ur, factor=False)
    model = pin.buildModelFromUrdf(str(path), pin.JointModelPlanar())
    data = model.createData()
    root = ET.parse(path).getroot()
    links = {lk.get("name"): lk for lk in root.findall("link")}
    wheels = [j for j in root.findall("joint") if j.get("type") == "continuous"]
    names = [w.get("name") for w in wheels]
    assert [str(c) for c in ur.q.q[3:]] == names
    rows = []
    for w in wheels:
        jid = model.getJointId(w.get("name"))
        place = model.jointPlacements[jid]  # in the root joint's frame, fixed links composed
        a = place.rotation @ np.array([float(x) for x in w.find("axis").get("xyz").split()])
        p = place.translation
        e = np.cross(a, [0.0, 0.0, 1.0])  # where a positive rate rolls the centre
        radius = float(links[w.find("child").get("link")].find("collision/geometry/cylinder").get("radius"))
        roll, side = np.zeros(model.nv), np.zeros(model.nv)
        for row, d in ((roll, e), (side, a)):  # d . (v + w z x p) with v, w of the planar joint
            row[:3] = d[0], d[1], -d[0] * p[1] + d[1] * p[0]
        roll[model.joints[jid].idx_v] = -radius
        rows += [roll, side]
    Ac = np.array(rows)
    wi = [model.joints[model.getJointId(n)].idx_v for n in names]
    rest = [i for i in range(model.nv) if i not in wi]
    S = np.zeros((model.nv, len(wi)))
    S[wi, range(len(wi))] = 1.0
    S[rest] = np.linalg.lstsq(Ac[:, rest], -Ac[:, wi], rcond=None)[0]
    assert np.allclose(Ac @ S, 0.0, atol=1e-14)  # S is constant in the root's frame: S_dot = 0
    for _ in range(5):
        qv, nu = rng.uniform(-3, 3, ur.n), rng.uniform(-2, 2, 2)
        qp = pin.neutral(model)
        qp[:4] = qv[0], qv[1], np.cos(qv[2]), np.sin(qv[2])
        for k, n in enumerate(names):
            j = model.joints[model.getJointId(n)]
            qp[j.idx_q], qp[j.idx_q + 1] = np.cos(qv[3 + k]), np.sin(qv[3 + k])
        M = pin.crba(model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, data, qp, S @ nu)
        Mb, Vb, _, _ = _at(D, ur, qv, nu)
        assert np.abs(Mb - S.T @ M @ S).max() <= 1e-9 * np.abs(Mb).max()
        assert np.abs(Vb - S.T @ C @ S).max() <= 1e-9 * np.abs(Vb).max()
        assert np.abs(Vb).max() > 0  # the comparison can fail


def test_merging_fixed_links_by_the_parallel_axis_theorem():
    """cart's chassis by hand: base_link's inertial (offset and turned), the lidar, the camera (pitched),
    two casters; the IMU has none."""
    found = read_urdf(uf.CART)
    P = {str(k): v for k, v in found.robot.parameters.items()}
    parts = [(6.0, [-0.08, 0, 0.04]), (0.4, [-0.02, 0, 0.16]), (0.15, [0.2 + 0.01 * np.cos(0.1), 0.03, 0]),
             (0.05, [0.2, 0, -0.04]), (0.05, [-0.3, 0, -0.04])]
    m = sum(p[0] for p in parts)
    c = sum(p[0] * np.array(p[1]) for p in parts) / m
    assert P["m_base_link"] == pytest.approx(m, rel=1e-14)
    assert P["xc_base_link"] == pytest.approx(c[0], rel=1e-12)
    assert P["yc_base_link"] == pytest.approx(c[1], rel=1e-12)
    # izz about the centre of mass: each part's own izz (the camera pitched by 0.1: izz' = cos^2 izz + sin^2 ixx)
    own = [0.12, 0.0003, np.cos(0.1) ** 2 * 0.0001 + np.sin(0.1) ** 2 * 0.0001, 0.000008, 0.000008]
    izz = sum(o + p[0] * ((p[1][0] - c[0]) ** 2 + (p[1][1] - c[1]) ** 2) for o, p in zip(own, parts, strict=True))
    assert P["I_base_link"] == pytest.approx(izz, rel=1e-12)
    assert sum("fixed, merged" in n for n in found.notes) == 6  # base_link, lidar, imu, camera, two casters


def test_near_horizontal_axes_are_accepted_with_one_line(tmp_path):
    """The cart's wheels are mounted with rpy="-1.57 0 0", as published files write it: a quarter turn to 8e-4
    rad, taken as one (exactly: no 1e-17 leftovers of cos(pi/2) in A(q)), said in one line."""
    notes = read_urdf(uf.CART).notes
    turned = [n for n in notes if "taken as multiples of pi/2" in n]
    assert len(turned) == 1 and "\n" not in turned[0] and "8.0e-04" in turned[0]
    assert not [n for n in notes if "taken as horizontal" in n]  # exact once the quarter turn is
    assert not [n for n in read_urdf(_exact(uf.CART, tmp_path)).notes if "pi/2" in n or "horizontal" in n]


def _mounted(tmp_path, yaw: str):
    """A two-wheeled robot whose body hangs under base_footprint by a fixed joint turned by ``yaw`` (the
    wheels then sit on the body's x axis, the body's y axis forward)."""
    wheel = ('<joint name="{n}" type="continuous"><parent link="body"/><child link="{n}_link"/>'
             '<origin xyz="{x} 0 0" rpy="0 1.5707963267948966 0"/><axis xyz="0 0 -1"/></joint>'
             '<link name="{n}_link"><inertial><mass value="0.3"/><inertia ixx="0.00025" ixy="0" ixz="0" iyy="0.00025" '
             'iyz="0" izz="0.0004"/></inertial><collision><geometry><cylinder radius="0.05" length="0.03"/></geometry>'
             '</collision></link>')
    text = ('<?xml version="1.0"?><robot name="mounted"><link name="base_footprint"/>'
            '<joint name="mount" type="fixed"><parent link="base_footprint"/><child link="body"/>'
            f'<origin xyz="0 0 0.05" rpy="0 0 {yaw}"/></joint>'
            '<link name="body"><inertial><origin xyz="0 -0.05 0.05"/><mass value="5.0"/>'
            '<inertia ixx="0.03" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.06"/></inertial></link>'
            + wheel.format(n="wl", x=-0.15) + wheel.format(n="wr", x=0.15) + "</robot>")
    path = tmp_path / f"mounted_{yaw}.urdf"
    path.write_text(text)
    return path


@pytest.mark.parametrize("yaw", ["1.5707963267948966", "1.57"])
def test_a_quarter_turn_on_a_fixed_joint_is_exact(tmp_path, yaw):
    """cos(pi/2) = 6e-17 in floating point put a sideways velocity of 6e-17 r into the pose point (kanayama
    refused it) and parted the mirror pair; 1.57 left 8e-4 and a Float the linear form could not read."""
    found = read_urdf(_mounted(tmp_path, yaw))
    robot = found.robot
    assert any("a mirror pair" in n for n in found.notes), found.notes
    assert not any(isinstance(a, sp.Float) for a in robot.A.atoms(sp.Number)), robot.A
    D = derive(robot)
    assert len(D.p) == 3
    assert [sp.simplify(e) for e in robot.A * D.S] == [0] * (robot.A.rows * D.S.cols)


def test_an_axle_off_the_body_axes_is_refused_naming_the_angle(tmp_path):
    with pytest.raises(ModelError, match=r"joint 'wl': its axle lies 72\.8 deg off the y axis of link 'base_footprint''s "
                                        r"frame: the pose frame's x axis must point the way the robot drives"):
        read_urdf(_mounted(tmp_path, "0.3"))


def test_an_inertia_no_rigid_body_has_is_noted(tmp_path):
    """A principal moment above the sum of the other two (MuJoCo refuses the file): one note naming the
    link; the shipped files have none."""
    path = tmp_path / "thin.urdf"
    path.write_text(uf.DIFF.replace(uf.inertial(0.5, 0.002, 0.004, 0.002), uf.inertial(0.5, 0.001, 0.004, 0.001), 1))
    notes = [n for n in read_urdf(path).notes if "A + B >= C" in n]
    assert len(notes) == 1 and notes[0].startswith("link 'wheel_right': its inertia's principal moments 0.001, 0.001, "
                                                   "0.004 break A + B >= C"), notes
    for shipped in (uf.PAPER, uf.CART):
        assert not [n for n in read_urdf(shipped).notes if "A + B >= C" in n]


def test_a_passive_caster_adds_mass_and_no_constraint(tmp_path):
    caster = [uf.link("swivel", uf.inertial(0.1, 1e-4, 1e-4, 1e-4)),
              uf.joint("swivel_joint", "continuous", "chassis", "swivel", "0.4 0 0", axis="0 0 1"),
              uf.link("caster_wheel", uf.inertial(0.1, 1e-4, 2e-4, 1e-4), '<cylinder radius="0.05" length="0.02"/>',
                      "1.5707963267948966 0 0"),
              uf.joint("caster_wheel_joint", "continuous", "swivel", "caster_wheel", "-0.03 0 -0.05")]
    path = tmp_path / "caster.urdf"
    path.write_text(uf.robot(uf.CHASSIS, uf.wheel("right", -0.25), uf.wheel("left", 0.25), *caster))
    free = read_urdf(path).robot  # the swivel as an articulation: a castor with its own angle
    assert [str(c) for c in free.q.q][-1] == "swivel_joint" and free.m == 4
    merged = read_urdf(path, passive=["swivel_joint"])
    r = merged.robot
    assert [str(c) for c in r.q.q] == ["x", "y", "phi", "wheel_right_joint", "wheel_left_joint"] and r.m == 3
    assert r.parameters[sp.Symbol("m_chassis")] == pytest.approx(5.2)
    assert any("passive joint 'swivel_joint'" in n for n in merged.notes)


def test_derive_urdf_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "gen"
    assert main(["derive", "--urdf", str(uf.PAPER), "--name", "paper_urdf", "--controllers", "kanayama",
                 "--unknown", "m_chassis,I_chassis,m_wheel,Ia_wheel,Id_wheel,xc_chassis", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert re.search(r"paper_urdf: \d+ files", text) and "(controller kanayama)" in text and "p:" in text
    assert (out / "paper_urdf" / "paper_urdf.c").is_file()


ERRORS = [
    ("xacro", '<?xml version="1.0"?><robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="x">'
              '<xacro:property name="r" value="0.1"/><link name="a"/></robot>', [], "run xacro first"),
    ("dollar", uf.DIFF.replace('radius="0.1"', 'radius="${r}"', 1), [], "run xacro first"),
    ("malformed", uf.DIFF.replace("</robot>", ""), [], "malformed XML"),
    ("no_wheel", uf.robot(uf.CHASSIS), [], "no wheel found"),
    ("no_radius", uf.robot(uf.CHASSIS, uf.wheel("right", -0.25, collision=""), uf.wheel("left", 0.25)), [],
     "give --wheel-radius wheel_right_joint=R"),
    ("box_wheel", uf.robot(uf.CHASSIS, uf.wheel("right", -0.25, collision='<box size="0.1 0.1 0.1"/>'),
                           uf.wheel("left", 0.25)), [], "no cylinder or sphere collision"),
    ("mesh", uf.robot(uf.CHASSIS, uf.wheel("right", -0.25, collision='<mesh filename="w.stl"/>'),
                      uf.wheel("left", 0.25)), [], "only mesh collisions"),
    ("axle_along_x", uf.robot(uf.CHASSIS, uf.wheel("right", -0.25), uf.wheel("left", 0.25, axis="1 0 0")), [],
     "joint 'wheel_left_joint': its axle lies 90.0 deg off the y axis of link 'chassis''s frame: the pose frame's x "
     "axis must point the way the robot drives"),
    # a wheel joint without <axis> (URDF's default 1 0 0): the message says so, whichever check meets it
    ("no_axis_one", uf.DIFF.replace('<axis xyz="0 1 0"/>', "", 1), [],
     "joint 'wheel_right_joint' has no <axis>, so URDF's default 1 0 0"),
    ("no_axis_both", uf.DIFF.replace('<axis xyz="0 1 0"/>', ""), [], "no <axis>, so URDF's default 1 0 0"),
    ("floating", uf.robot(uf.link("world"), uf.joint("float", "floating", "world", "chassis"), uf.CHASSIS,
                          uf.wheel("right", -0.25), uf.wheel("left", 0.25)), [], "is floating"),
    ("planar", uf.robot(uf.link("world"), uf.joint("plane", "planar", "world", "chassis"), uf.CHASSIS,
                        uf.wheel("right", -0.25), uf.wheel("left", 0.25)), [], "is planar"),
    ("no_inertial_wheel", uf.robot(uf.CHASSIS, uf.wheel("right", -0.25, with_inertial=False), uf.wheel("left", 0.25)),
     [], "link 'wheel_right' has no mass (no <inertial>, or mass 0)"),
    ("no_inertial_body", uf.robot(uf.link("chassis"), uf.wheel("right", -0.25), uf.wheel("left", 0.25)), [],
     "link 'chassis' has no mass (no <inertial>, or mass 0"),
    ("wheels_off_one_plane", uf.robot(uf.CHASSIS, uf.wheel("right", -0.25), uf.wheel("left", 0.25, radius=0.12)), [],
     "the driven wheels do not stand on one ground plane: wheel 'wheel_right_joint' (centre at z = 0.1 m, radius 0.1 m) "
     "touches it 0.02 m above wheel 'wheel_left_joint'"),
    ("skid_steer", uf.robot(uf.CHASSIS, uf.wheel("right", -0.25), uf.wheel("left", 0.25),
                            uf.wheel("rear_right", -0.25, x=-0.4), uf.wheel("rear_left", 0.25, x=-0.4)), [],
     "degree(s) of freedom"),
    ("two_roots", uf.robot(uf.CHASSIS, uf.link("stray"), uf.wheel("right", -0.25), uf.wheel("left", 0.25)), [],
     "expected one root link"),
    ("bad_unknown", uf.DIFF, ["--unknown", "m_chasis"], "--unknown names 'm_chasis'"),
    ("bad_radius_arg", uf.DIFF, ["--wheel-radius", "wheel_right_joint"], "--wheel-radius takes JOINT=R"),
    ("bad_radius_joint", uf.DIFF, ["--wheel-radius", "nope=0.1"], "no joint 'nope'"),
    ("radius_against_cylinder", uf.DIFF, ["--wheel-radius", "wheel_left_joint=0.12"],
     "--wheel-radius wheel_left_joint=0.12 disagrees with the collision cylinder of 'wheel_left' (radius 0.1)"),
    ("driven_wheel_passive", uf.DIFF, ["--passive", "wheel_left_joint"],
     "a motion no input drives (a driven wheel named --passive, or one wheel short?)"),
    ("bad_controller", uf.DIFF, ["--controllers", "kanayama,pid"], "no controller 'pid' in the library"),
    ("missing_file", None, [], "cannot read the URDF"),
    ("stale", uf.DIFF, ["--if-stale"], "--if-stale goes with derive/*.py"),
    # issue 22, found by a hostile tester: the tree itself
    ("duplicate_link", uf.robot(uf.CHASSIS, uf.link("chassis", uf.inertial(1.0, 0.1, 0.1, 0.1)), uf.wheel("right", -0.25),
                                uf.wheel("left", 0.25)), [], "two <link>s are named 'chassis'"),
    ("duplicate_joint", uf.DIFF.replace('"wheel_left_joint"', '"wheel_right_joint"'), [],
     "two <joint>s are named 'wheel_right_joint'"),
    ("missing_child", uf.robot(uf.CHASSIS, uf.wheel("right", -0.25), uf.wheel("left", 0.25),
                               uf.joint("ghost_joint", "fixed", "chassis", "nosuch_link")), [],
     "joint 'ghost_joint' names child link 'nosuch_link', which the file does not define"),
    ("two_parents", uf.robot(uf.CHASSIS, uf.wheel("right", -0.25), uf.wheel("left", 0.25),
                             uf.joint("again_joint", "fixed", "chassis", "wheel_right")), [],
     "link 'wheel_right' is the child of two joints"),
    ("loop", uf.robot(uf.CHASSIS, uf.wheel("right", -0.25), uf.wheel("left", 0.25),
                      uf.joint("back_joint", "fixed", "wheel_right", "chassis")), [], "the joints form a loop"),
    ("bad_name", uf.DIFF, ["--name", "_x"], "--name '_x': a robot's name is a letter"),
]


@pytest.mark.parametrize(("case", "text", "extra", "message"), ERRORS, ids=[e[0] for e in ERRORS])
def test_bad_files_get_one_line_and_nothing_written(case, text, extra, message, tmp_path, capsys):
    path = tmp_path / f"{case}.urdf"
    if text is not None:
        path.write_text(text)
    out = tmp_path / "gen"
    assert main(["derive", "--urdf", str(path), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("nhcodegen: error: ") and message in err, err
    assert not out.exists()


def test_a_robot_name_that_is_not_an_identifier_is_made_one(tmp_path, capsys):
    """<robot name="../../evil">: the module name keeps the letters (a leading '_' reached CasADi)."""
    path = tmp_path / "x.urdf"
    path.write_text(uf.DIFF.replace('name="fresh"', 'name="../../evil"', 1))
    assert main(["derive", "-q", "--urdf", str(path), "--out", str(tmp_path / "gen")]) == 0
    assert (tmp_path / "gen" / "evil" / "__init__.py").is_file()


def test_derive_urdf_does_not_delete_what_it_did_not_write(tmp_path, capsys):
    """derive --urdf into a folder of its own earlier output holding a file of the user's: refused in one
    line, everything kept (it replaced the folder whole, while derive of a description refused)."""
    path = tmp_path / "fresh.urdf"
    path.write_text(uf.DIFF)
    out = tmp_path / "gen"
    assert main(["derive", "-q", "--urdf", str(path), "--out", str(out)]) == 0
    (out / "fresh" / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main(["derive", "-q", "--urdf", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds 'notes.txt', which nhcodegen did not write" in err, err
    assert (out / "fresh" / "notes.txt").read_text() == "mine"


def test_a_radius_on_the_command_line_makes_a_wheel(tmp_path):
    path = tmp_path / "meshes.urdf"
    path.write_text(uf.robot(uf.CHASSIS, uf.wheel("right", -0.25, collision='<mesh filename="w.stl"/>'),
                             uf.wheel("left", 0.25, collision='<mesh filename="w.stl"/>')))
    r = read_urdf(path, wheel_radius={"wheel_right_joint": 0.1, "wheel_left_joint": 0.1}).robot
    assert r.parameters[sp.Symbol("r_wheel_joint")] == 0.1


def test_robot_from_urdf_errors_are_model_errors(tmp_path):
    path = tmp_path / "x.urdf"
    path.write_text(uf.robot(uf.CHASSIS))
    with pytest.raises(ModelError, match=r"^x.urdf: no wheel found"):
        Robot.from_urdf(path)


def test_a_namespace_and_a_commented_xacro_include_are_not_xacro(tmp_path):
    """Published expanded URDFs (TurtleBot3's) keep xmlns:xacro and a commented-out xacro:include."""
    path = tmp_path / "expanded.urdf"
    path.write_text(uf.DIFF.replace('<robot name="fresh">', '<robot name="fresh" xmlns:xacro="http://ros.org/wiki/xacro">'
                                    '\n<!-- <xacro:include filename="$(find x)/y.urdf"/> -->'))
    assert read_urdf(path).robot.n == 5
    path.write_text(path.read_text().replace("<!-- <xacro:include", '<xacro:arg name="ns" default=""/><!-- '))
    with pytest.raises(ModelError, match=r"a xacro:arg element\): run xacro first"):
        read_urdf(path)


def test_urdf_options_need_urdf(capsys):
    assert main(["derive", "--controllers", "kanayama", "--out", "/nonexistent/never"]) == 2
    assert "--controllers goes with --urdf FILE" in capsys.readouterr().err


def test_wheels_of_two_radii_on_one_axle_share_the_geometry_and_derive(tmp_path):
    """Mirrored on the axle, 0.12 m and 0.1 m wheels (the larger one's centre 2 cm higher: one ground plane):
    b and x shared, a radius each; p is minimal (rank = len(p)) where separate geometry for each wheel left
    a p no motion could tell apart."""
    left = uf.wheel("left", 0.25, radius=0.12).replace('xyz="0.0 0.25 0.1"', 'xyz="0.0 0.25 0.12"')
    assert 'xyz="0.0 0.25 0.12"' in left
    path = tmp_path / "two_radii.urdf"
    path.write_text(uf.robot(uf.CHASSIS, uf.wheel("right", -0.25), left))
    found = read_urdf(path)
    note = next(n for n in found.notes if "mirrored on one axle" in n)
    assert "radii 0.1 and 0.12 m differ" in note and "r_wheel_right_joint" in note and "r_wheel_left_joint" in note
    P = {str(k): v for k, v in found.robot.parameters.items()}
    assert P["r_wheel_right_joint"] == 0.1 and P["r_wheel_left_joint"] == 0.12 and P["b_wheel_joint"] == 0.25
    D = derive(found.robot)
    assert D.regressor.rank == len(D.p)


def test_a_revolute_wheel_with_limits_is_taken_as_continuous_with_a_note(tmp_path):
    text = uf.DIFF.replace('name="wheel_right_joint" type="continuous"', 'name="wheel_right_joint" type="revolute"')
    text = text.replace('<axis xyz="0 1 0"/></joint>', '<axis xyz="0 1 0"/><limit lower="-3.14" upper="3.14" effort="5" '
                                                      'velocity="10"/></joint>', 1)
    path = tmp_path / "limited.urdf"
    path.write_text(text)
    found = read_urdf(path)
    assert any("taken as continuous" in n and "[-3.14, 3.14] rad" in n for n in found.notes), found.notes
