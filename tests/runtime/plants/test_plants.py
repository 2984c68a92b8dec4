"""The plants behind the control loop (nhcodegen/runtime/plants): the model plant against scipy's
solve_ivp, the MuJoCo plant against the model plant in open loop (the same torque signal, controller
off) and against the paper's rolling kinematics (eq. 28), its divergence errors and the [plant] table's
errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from scipy.integrate import solve_ivp

from nhcodegen.errors import PlantDiverged, ScenarioError
from nhcodegen.runtime.loader import generated_dir, load
from nhcodegen.runtime.plants import make_plant, plant_spec

HERE = Path(".")
DT = 1e-3  # the control period: torques held for 1 ms


def torque(t: float) -> np.ndarray:
    """An open-loop signal that drives, turns both ways and speeds up (N m)."""
    return np.array([0.8 + 0.5 * np.sin(1.3 * t), 0.8 - 0.5 * np.sin(0.7 * t)])


def run(table, t_end: float, backend: str = "python"):
    plant = make_plant("diffdrive", table, backend=backend, base_dir=HERE)
    plant.reset(np.zeros(5), np.zeros(2))
    for k in range(round(t_end / DT)):
        plant.advance(torque(k * DT), DT)
    return plant


@pytest.fixture(scope="module")
def model_run():
    return run(None, 3.0)


def test_model_plant_matches_solve_ivp(model_run):
    """RK4 on plant_rhs with the torque held per interval equals an accurate solve_ivp of the same ODE."""
    m = load("diffdrive", "python")
    p = np.array([m.PHYSICAL_DEFAULTS[n] for n in m.PHYSICAL_NAMES])
    x = np.zeros(7)
    for k in range(300):  # 0.3 s of held intervals of 10 ms
        tau = torque(k * 0.01)
        x = solve_ivp(lambda t, y, tau=tau: m.plant_rhs(y, tau, p), (0, 0.01), x, rtol=1e-11, atol=1e-12).y[:, -1]
    plant = make_plant("diffdrive", {"kind": "model", "timestep": 2e-3}, backend="python", base_dir=HERE)
    plant.reset(np.zeros(5), np.zeros(2))
    for k in range(300):
        plant.advance(torque(k * 0.01), 0.01)
    q, nu = plant.state()
    assert np.allclose(np.concatenate([q, nu]), x, atol=1e-8)
    assert plant.t == pytest.approx(3.0)
    assert plant.diagnostics() == {"plant": "model", "timestep": 2e-3, "integrator": "rk4", "steps": 1500}


def test_model_plant_same_on_both_backends(model_run):
    """The C backend runs each interval in one call of <prefix>_plant_advance: the same numbers."""
    c = run(None, 3.0, backend="c")
    assert c._in_c and not model_run._in_c
    for a, b in zip(model_run.state(), c.state(), strict=True):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.fixture(scope="module")
def mujoco_runs():
    """The open-loop run on MuJoCo with contacts from soft (MuJoCo's default time constant) to stiff."""
    return {tc: run({"kind": "mujoco", "solref": tc}, 3.0) for tc in (0.02, 0.005, 0.0005)}


def test_mujoco_open_loop_follows_model_plant_closer_as_contact_stiffens(model_run, mujoco_runs):
    qm, num = model_run.state()
    errors = []
    for tc, plant in mujoco_runs.items():
        q, nu = plant.state()
        errors.append(np.hypot(q[0] - qm[0], q[1] - qm[1]))
        assert abs(q[2] - qm[2]) < 0.02, tc
        assert np.allclose(nu, num, rtol=0.02), tc  # wheel rates within 2 %
    assert np.hypot(qm[0], qm[1]) > 1.0  # the robot went somewhere
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[0] < 0.02 and errors[2] < 2e-4, errors


def _slip_by_numpy(plant) -> np.ndarray:
    """Each wheel's (longitudinal, lateral) slip at its contacts now, written with numpy: the material point's
    velocity v + w x r along the wheel's heading and along its axle flattened onto the ground."""
    import mujoco

    d, out = plant.d, []
    pairs, points = d.contact.geom[: d.ncon], d.contact.pos[: d.ncon]
    for _, jnt, g in plant.map.wheels:
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(plant.mj, d, mujoco.mjtObj.mjOBJ_GEOM, g, vel, 0)
        axle = d.xaxis[jnt].copy()
        axle[2] = 0.0
        lateral = axle / np.linalg.norm(axle)
        heading = np.array([-lateral[1], lateral[0], 0.0])
        for c in np.flatnonzero((pairs[:, 0] == g) | (pairs[:, 1] == g)):
            v = vel[3:] + np.cross(vel[:3], points[c] - d.geom_xpos[g])
            out.append(np.abs([v @ heading, v @ lateral]))
    return np.array(out)


def test_the_slip_sample_is_numpys_arithmetic():
    """The plant's slip sample (in floats, for speed) gives what the numpy form gives, to the bit, on a
    state with every wheel on the ground and slipping a little (the soft contact, 0.5 s in)."""
    plant = run({"kind": "mujoco", "solref": 0.02}, 0.5)
    want = _slip_by_numpy(plant)
    assert want.shape == (2, 2) and (want > 0).all()
    plant._slip_max[:] = 0.0
    plant._slip_sq[:] = 0.0
    plant._sample()
    np.testing.assert_array_equal(plant._slip_max, want)
    np.testing.assert_array_equal(plant._slip_sq, want * want)


def test_mujoco_rolls_by_the_papers_kinematics(mujoco_runs):
    """MuJoCo's chassis velocity is eq. (28) of its wheel rates: v = r (nu1 + nu2)/2, w = r (nu1 - nu2)/(2 b),
    x_dot = v cos(phi), y_dot = v sin(phi) (the no-slip constraint A S = 0 holds along the run)."""
    plant = mujoco_runs[0.0005]
    b, r = 0.75, 0.15
    q, nu = plant.state()
    q_dot = plant.d.qvel[plant.map.qvel]
    v, w = r * (nu[0] + nu[1]) / 2, r * (nu[0] - nu[1]) / (2 * b)
    assert np.allclose(q_dot[:3], [v * np.cos(q[2]), v * np.sin(q[2]), w], atol=2e-4)
    assert abs(v) > 0.5
    diag = plant.diagnostics()
    assert diag["no_slip_residual_max"] < 2e-4
    assert mujoco_runs[0.02].diagnostics()["no_slip_residual_max"] > 10 * diag["no_slip_residual_max"]


def test_mujoco_slip_diagnostics(mujoco_runs):
    stiff, soft = mujoco_runs[0.0005].diagnostics(), mujoco_runs[0.02].diagnostics()
    assert stiff["plant"] == "mujoco" and stiff["model"] == "diffdrive.xml"
    assert stiff["solref"] == [0.0005, 1.0] and stiff["friction"] == 2.0 and stiff["timestep"] == 2e-4
    assert stiff["steps"] == 15000 and stiff["slip_samples"] == 300
    assert set(stiff["slip"]) == {"wheel_r", "wheel_l"}
    for wheel, s in stiff["slip"].items():
        assert 0 < s["lateral_rms"] <= s["lateral_max"] < 2e-4, wheel
        assert 0 < s["longitudinal_rms"] <= s["longitudinal_max"] < 2e-4, wheel
        assert soft["slip"][wheel]["lateral_rms"] > 10 * s["lateral_rms"]


def test_mujoco_without_actuators_drives_the_joints_from_B_bar(tmp_path):
    """A model without actuators named after TAU_NAMES: each input drives the coordinate that B_bar = S^T B
    says, here the wheel angles, and the run is the same as with the model's motors."""
    text = (generated_dir("diffdrive") / "diffdrive.xml").read_text()
    start = text.index("<actuator>")
    (tmp_path / "bare.xml").write_text(text[:start] + text[text.index("</actuator>") + len("</actuator>"):])
    plants = [make_plant("diffdrive", {"kind": "mujoco", **extra}, backend="python", base_dir=tmp_path)
              for extra in ({}, {"model": "bare.xml"})]
    for p in plants:
        p.reset(np.zeros(5), np.array([1.0, 0.5]))
        for k in range(200):
            p.advance(torque(k * DT), DT)
    assert plants[1].map.actuators is None and list(plants[1].map.tau_gains) == [1.0, 1.0]
    assert np.allclose(plants[0].state()[0], plants[1].state()[0], atol=1e-12)


# Section IV's robot as a URDF: the root link at the axle's midpoint with its centre of mass d = 0.3 m
# ahead, cylinder wheels (the plant makes them spheres), a caster on a fixed joint, a collision box
# for the chassis (switched off), no base joint (MuJoCo's import would fuse the root into the world)
URDF = """\
<?xml version="1.0"?>
<robot name="diffdrive">
  <link name="base_link">
    <inertial><origin xyz="0.3 0 0"/><mass value="30"/><inertia ixx="8" iyy="8" izz="15.625" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.3 0 0.1"/><geometry><box size="1.0 1.0 0.2"/></geometry></collision>
  </link>
  <link name="wheel_r">
    <inertial><mass value="1"/><inertia ixx="0.0025" iyy="0.005" izz="0.0025" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.15" length="0.05"/></geometry></collision>
  </link>
  <link name="wheel_l">
    <inertial><mass value="1"/><inertia ixx="0.0025" iyy="0.005" izz="0.0025" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.15" length="0.05"/></geometry></collision>
  </link>
  <link name="caster">
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="theta_r" type="continuous"><parent link="base_link"/><child link="wheel_r"/>
    <origin xyz="0 -0.75 0"/><axis xyz="0 1 0"/></joint>
  <joint name="theta_l" type="continuous"><parent link="base_link"/><child link="wheel_l"/>
    <origin xyz="0 0.75 0"/><axis xyz="0 1 0"/></joint>
  <joint name="caster_mount" type="fixed"><parent link="base_link"/><child link="caster"/><origin xyz="0.6 0 -0.1"/></joint>
</robot>
"""


def test_mujoco_from_urdf_is_the_shipped_mjcf(tmp_path):
    """The URDF, given a planar base and sphere wheels by the plant, runs as the shipped MJCF does."""
    (tmp_path / "dd.urdf").write_text(URDF)
    plants = [make_plant("diffdrive", {"kind": "mujoco", **extra}, backend="python", base_dir=tmp_path)
              for extra in ({}, {"model": "dd.urdf"})]
    mj = plants[1].mj
    assert [mj.joint(j).name for j in range(mj.njnt)] == ["x", "y", "base_z", "phi", "theta_r", "theta_l"]
    assert list(mj.body_mass) == [0.0, 30.0, 1.0, 1.0, 0.0]  # the caster link has no <inertial>: massless
    assert plants[1].diagnostics()["model"] == "dd.urdf"
    for p in plants:
        p.reset(np.zeros(5), np.array([1.0, 0.5]))
        for k in range(1000):
            p.advance(torque(k * DT), DT)
    (q0, nu0), (q1, nu1) = plants[0].state(), plants[1].state()
    assert np.hypot(q0[0], q0[1]) > 0.2
    assert np.allclose(q0, q1, atol=1e-5) and np.allclose(nu0, nu1, rtol=1e-4)
    assert set(plants[1].diagnostics()["slip"]) == {"wheel_r", "wheel_l"}


def _run_urdf(tmp_path, name: str, text: str):
    (tmp_path / name).write_text(text)
    p = make_plant("diffdrive", {"kind": "mujoco", "model": name}, backend="python", base_dir=tmp_path)
    p.reset(np.zeros(5), np.array([1.0, 0.5]))
    for k in range(1000):
        p.advance(torque(k * DT), DT)
    return p


def _cylinder_stl(path, radius: float, length: float, n: int = 24) -> None:
    """A closed cylinder about z as a binary STL (MuJoCo reads binary STL only)."""
    import struct

    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = [(radius * np.cos(a), radius * np.sin(a)) for a in ang]
    tris = []
    for k in range(n):
        (x0, y0), (x1, y1) = ring[k], ring[(k + 1) % n]
        lo, hi = -length / 2, length / 2
        tris += [((x0, y0, lo), (x1, y1, lo), (x1, y1, hi)), ((x0, y0, lo), (x1, y1, hi), (x0, y0, hi)),
                 ((0, 0, hi), (x0, y0, hi), (x1, y1, hi)), ((0, 0, lo), (x1, y1, lo), (x0, y0, lo))]
    with open(path, "wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", len(tris)))
        for tri in tris:
            fh.write(struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v) for v in tri) + b"\0\0")


@pytest.mark.parametrize("change", ["box wheels", "mesh wheels", "a revolute wheel with limits"])
def test_mujoco_from_urdf_makes_every_wheel_a_sphere_and_unlimited(tmp_path, change):
    """A wheel whose collision is a box (or a mesh) becomes a sphere of the radius the module was derived with
    (it was left a box: 0.08 m of lateral slip a run), and a revolute wheel's limits are dropped (MuJoCo held
    the wheel at them and the robot spun in place): both run as the cylinder wheels do."""
    import mujoco

    cylinder = '<geometry><cylinder radius="0.15" length="0.05"/></geometry>'
    if change == "box wheels":
        text = URDF.replace(cylinder, '<geometry><box size="0.3 0.3 0.05"/></geometry>')
    elif change == "mesh wheels":  # a mesh of another size: the sphere takes the module's radius, not the mesh's
        _cylinder_stl(tmp_path / "wheel.stl", 0.1, 0.05)
        text = URDF.replace(cylinder, '<geometry><mesh filename="wheel.stl"/></geometry>')
    else:
        text = URDF.replace('<joint name="theta_l" type="continuous">', '<joint name="theta_l" type="revolute">').replace(
            '<origin xyz="0 0.75 0"/><axis xyz="0 1 0"/></joint>',
            '<origin xyz="0 0.75 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="9" velocity="9"/></joint>')
    assert text != URDF
    ref, got = _run_urdf(tmp_path, "dd.urdf", URDF), _run_urdf(tmp_path, "changed.urdf", text)
    mj = got.mj
    for name in ("wheel_r", "wheel_l"):
        g = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert int(mj.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_SPHERE) and mj.geom_size[g][0] == 0.15
    assert not mj.jnt_limited.any()
    (q0, nu0), (q1, nu1) = ref.state(), got.state()
    assert abs(q1[4]) > 1.4  # past the limit of 1 rad the file gives
    np.testing.assert_allclose(q1, q0, atol=1e-9)
    np.testing.assert_allclose(nu1, nu0, atol=1e-9)


def test_a_package_uri_gets_a_hint(tmp_path):
    text = URDF.replace('<geometry><sphere radius="0.05"/></geometry>',
                        '<geometry><mesh filename="package://mybot/meshes/caster.stl"/></geometry>')
    (tmp_path / "pkg.urdf").write_text(text)
    with pytest.raises(ScenarioError, match="MuJoCo does not resolve package:// paths: write the mesh paths relative"):
        make_plant("diffdrive", {"kind": "mujoco", "model": "pkg.urdf"}, backend="python", base_dir=tmp_path)


TRAILER_MJCF = """\
<mujoco><worldbody><geom name="ground" type="plane" size="0 0 1"/>
  <body name="base"><joint name="x" type="slide" axis="1 0 0"/><joint name="y" type="slide" axis="0 1 0"/>
    <joint name="phi" type="hinge" axis="0 0 1"/><inertial pos="0 0 0" mass="10" diaginertia="1 1 1"/>
    <body name="wr" pos="0 -0.3 0.1"><joint name="theta_r" type="hinge" axis="0 1 0"/>
      <geom name="wr" type="sphere" size="0.1" mass="1"/></body>
    <body name="wl" pos="0 0.3 0.1"><joint name="theta_l" type="hinge" axis="0 1 0"/>
      <geom name="wl" type="sphere" size="0.1" mass="1"/></body>
    <body name="caster" pos="0.4 0 0.05"><joint name="caster_spin" type="hinge" axis="0 1 0"/>
      <geom name="caster" type="sphere" size="0.05" mass="0.1"/></body>
    <body name="trailer" pos="-0.3 0 0.1"><joint name="hitch" type="hinge" axis="0 0 1"/>
      <geom name="bar" type="capsule" fromto="0 0 0 -0.6 0 0" size="0.02" contype="0" conaffinity="0" mass="1"/>
      <body name="tw" pos="-0.6 0 0"><joint name="trailer_wheel" type="hinge" axis="0 1 0"/>
        <geom name="tw" type="sphere" size="0.1" mass="0.5"/></body></body>
  </body></worldbody>
  <actuator><motor name="tau_r" joint="theta_r"/><motor name="tau_l" joint="theta_l"/></actuator></mujoco>
"""


def test_a_trailers_free_wheel_rolls_on_friction_and_a_caster_does_not(tmp_path):
    """A hinge no coordinate names, below a body on a coordinate's hinge (a trailer's wheel, a swivelling
    caster's wheel), is a wheel: the description lets it roll, not slide along its axle, so it gets the
    wheels' friction and its slip is reported; one on the root body (a caster the description merged as
    passive) stays frictionless."""
    from types import SimpleNamespace

    import mujoco

    from nhcodegen.runtime.plants.mujoco_model import joint_mapping

    mj = mujoco.MjModel.from_xml_string(TRAILER_MJCF)
    m = SimpleNamespace(Q_NAMES=("x", "y", "phi", "theta_r", "theta_l", "hitch"), POSE_NAMES=("x", "y", "phi"),
                        TAU_NAMES=("tau_r", "tau_l"), ROBOT="fake")
    wheels = joint_mapping(mj, m, np.zeros(0), "t.toml").wheels
    named = {mj.geom(g).name: c for c, _, g in wheels}
    assert named == {"wr": "theta_r", "wl": "theta_l", "tw": "trailer_wheel"}


def test_mujoco_reset_starts_from_q0_and_nu0():
    plant = make_plant("diffdrive", {"kind": "mujoco"}, backend="python", base_dir=HERE)
    q0, nu0 = np.array([1.0, -2.0, 0.5, 0.3, -0.2]), np.array([2.0, 1.0])
    plant.reset(q0, nu0)
    q, nu = plant.state()
    assert np.allclose(q, q0) and np.allclose(nu, nu0) and plant.t == 0.0
    plant.advance([0.0, 0.0], 0.05)
    assert plant.t == pytest.approx(0.05)
    q, nu = plant.state()
    assert np.hypot(q[0] - 1.0, q[1] + 2.0) > 0.005  # it moves off along its heading
    with pytest.raises(ValueError, match="q0 and nu0 need 5 and 2 entries"):
        plant.reset(np.zeros(4), np.zeros(2))


@pytest.mark.parametrize("tau, what", [(1e5, "BADQACC"), (1e12, "BADCTRL")])
def test_mujoco_instability_is_one_line_error_with_the_time(tau, what, tmp_path, monkeypatch, capfd):
    """MuJoCo would reset the model to its initial pose and go on; the plant stops with the time instead.
    1e5 N m spins the wheels until MuJoCo's accelerations blow up; 1e12 N m is a bad control at once.
    MuJoCo's own warning neither prints nor writes MUJOCO_LOG.TXT."""
    monkeypatch.chdir(tmp_path)
    plant = make_plant("diffdrive", {"kind": "mujoco"}, backend="python", base_dir=HERE)
    plant.reset(np.zeros(5), np.zeros(2))
    plant.advance([0.5, 0.5], 0.1)
    with pytest.raises(PlantDiverged) as exc:
        for _ in range(300):
            plant.advance([tau, -tau], 0.01)
    msg = str(exc.value)
    assert "\n" not in msg and exc.value.t == pytest.approx(plant.t) and exc.value.t >= 0.1
    assert msg.startswith(f"the plant diverged at t = {exc.value.t:.6g} s: MuJoCo reported an instability ({what})")
    q, _ = plant.state()
    assert np.all(np.isfinite(q))
    assert list(tmp_path.iterdir()) == [] and "WARNING" not in capfd.readouterr().err


@pytest.mark.parametrize("backend", ["python", "c"])
def test_model_plant_non_finite_is_one_line_error_with_the_time(backend):
    plant = make_plant("diffdrive", None, backend=backend, base_dir=HERE)
    plant.reset(np.zeros(5), np.zeros(2))
    plant.advance([0.5, 0.5], 0.02)
    with pytest.raises(PlantDiverged, match=r"^the plant diverged at t = 0.02 s: the model plant's state '\w+' "
                                             r"became non-finite"):
        plant.advance([np.inf, 0.0], 0.01)


def _bare_model(tmp_path: Path, drop: str) -> None:
    text = (generated_dir("diffdrive") / "diffdrive.xml").read_text()
    text = text.replace(f'joint name="{drop}"', 'joint name="other"').replace(f'joint="{drop}"', 'joint="other"')
    (tmp_path / "m.xml").write_text(text)


@pytest.mark.parametrize("table, message", [
    ("x", r"\[plant\] must be a table"),
    ({"kind": "mujuco"}, r"key 'plant.kind' must be one of model, mujoco, got 'mujuco' \(did you mean 'mujoco'\?\)"),
    ({"kind": "model", "solref": 0.001}, r"unknown key 'plant.solref' \(only with kind = \"mujoco\"\)"),
    ({"kind": "mujoco", "timestep": 0}, r"key 'plant.timestep' must be positive, got 0"),
    ({"kind": "mujoco", "timstep": 1e-4}, r"unknown key 'plant.timstep' \(did you mean 'timestep'\?\)"),
    ({"kind": "mujoco", "solref": 0.0001}, r"key 'plant.solref': the contact time constant 0.0001 s is below two timesteps"),
    ({"kind": "mujoco", "timestep": 0.05}, r"key 'plant.timestep' = 0.05 s is too long for the default contact time constant"),
    ({"kind": "mujoco", "solref": [0.001]}, r"key 'plant.solref' must be a time constant \(s\) or \[time constant"),
    ({"kind": "mujoco", "solref": [0.001, -1]}, r"key 'plant.solref\[1\]' must be positive"),
    ({"kind": "mujoco", "friction": -2}, r"key 'plant.friction' must be positive, got -2"),
    ({"kind": "mujoco", "friction": "high"}, r"key 'plant.friction' must be a number, got 'high'"),
    ({"kind": "mujoco", "model": "robot.stl"}, r"key 'plant.model' must name an MJCF \(.xml\) or URDF \(.urdf\)"),
])
def test_bad_plant_tables(table, message):
    with pytest.raises(ScenarioError, match=r"^scenario s.toml: " + message) as exc:
        make_plant("diffdrive", table, backend="python", base_dir=HERE, src="s.toml")
    assert "\n" not in str(exc.value)


def test_bad_plant_models(tmp_path):
    def err(table, module="diffdrive") -> str:
        with pytest.raises(ScenarioError) as exc:
            make_plant(module, table, backend="python", base_dir=tmp_path, src="s.toml")
        assert "\n" not in str(exc.value)
        return str(exc.value)

    assert "key 'plant.model': no such file" in err({"kind": "mujoco", "model": "none.xml"})
    (tmp_path / "broken.xml").write_text("<mujoco><worldbody><body></mujoco>")
    assert err({"kind": "mujoco", "model": "broken.xml"}).startswith("scenario s.toml: plant model broken.xml: ")
    _bare_model(tmp_path, "theta_l")
    msg = err({"kind": "mujoco", "model": "m.xml"})
    assert "plant model has no joint 'theta_l' (every coordinate of diffdrive" in msg
    assert "'unicycle' ships no model" in err({"kind": "mujoco"}, "unicycle")
    (tmp_path / "two.urdf").write_text(URDF.replace('<joint name="theta_l" type="continuous"><parent link="base_link"/>',
                                                    '<joint name="theta_l" type="continuous"><parent link="caster"/>')
                                       .replace('<link name="caster">', '<link name="free"/><link name="caster">'))
    assert "a URDF plant needs one root link" in err({"kind": "mujoco", "model": "two.urdf"})


def test_plant_spec_defaults():
    assert plant_spec(None).kind == "model" and plant_spec({}).timestep == 1e-3
    s = plant_spec({"kind": "mujoco", "solref": [0.001, 0.8], "friction": 1})
    assert (s.timestep, s.solref, s.friction, s.model) == (2e-4, (0.001, 0.8), 1.0, None)


def test_docs_plants_python_runs_as_written(tmp_path):
    """docs/plants.md's Python example runs, in a fresh folder, and its MuJoCo run is within 1e-3 m."""
    import re
    import subprocess
    import sys

    text = (ROOT / "docs" / "plants.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks
    (tmp_path / "plants_doc.py").write_text("\n".join(blocks))
    proc = subprocess.run([sys.executable, "plants_doc.py"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    diff = float(re.search(r"MuJoCo - model: (\S+) m", proc.stdout).group(1))
    assert 0 < diff < 1e-3, proc.stdout


def test_derive_ships_the_plant_model(tmp_path):
    """Robot(plant_model=...) relative to the description: the file is copied into the generated folder,
    declared as PLANT_MODEL and part of the digest; a wrong suffix or a missing file is one line."""
    from nhcodegen.errors import ModelError
    from nhcodegen.pipeline import derive_file

    root = ROOT
    src = tmp_path / "derive"
    src.mkdir()
    text = (root / "derive" / "unicycle.py").read_text().replace('name="unicycle"', 'name="uni"')
    with_model = text.replace("robot = Robot(\n", 'robot = Robot(\n    plant_model="uni.xml",\n', 1)
    assert with_model != text
    (src / "uni.py").write_text(with_model)
    (src / "uni.xml").write_text("<mujoco model=\"uni\"/>\n")
    out = tmp_path / "generated"
    res = derive_file(src / "uni.py", out)[0]
    assert (out / "uni" / "uni.xml").read_text() == "<mujoco model=\"uni\"/>\n"
    assert 'PLANT_MODEL = "uni.xml"' in (out / "uni" / "__init__.py").read_text()
    digest = res.spec.inputs_digest
    (src / "uni.xml").write_text("<mujoco model=\"uni2\"/>\n")
    assert derive_file(src / "uni.py", out)[0].spec.inputs_digest != digest  # the model is part of the source
    (src / "uni.xml").unlink()
    with pytest.raises(ModelError, match=r"^uni: plant_model: no such file .*uni.xml$"):
        derive_file(src / "uni.py", out)
    (src / "uni.py").write_text(with_model.replace('"uni.xml"', '"uni.stl"'))
    with pytest.raises(ModelError, match=r"plant_model must be an MJCF \(.xml\) or URDF \(.urdf\) file, got 'uni.stl'"):
        derive_file(src / "uni.py", out)
    assert (out / "uni" / "__init__.py").exists()  # the failed derivations left the folder as it was


@pytest.mark.parametrize("table", [None, {"kind": "mujoco"}])
def test_bad_advance_arguments(table):
    from nhcodegen.errors import InputError

    plant = make_plant("diffdrive", table, backend="python", base_dir=HERE)
    plant.reset(np.zeros(5), np.zeros(2))
    for duration in (0.0, -1e-3, float("nan"), "1ms"):
        with pytest.raises(InputError, match=r"^plant advance: the duration must be a positive number of seconds"):
            plant.advance([0.1, 0.1], duration)
    with pytest.raises(InputError, match=r"^plant advance: tau needs 2 entries \(tau_r, tau_l\), got 3$"):
        plant.advance([0.1, 0.1, 0.1], 1e-3)
    assert plant.t == 0.0


def test_plant_advance_of_the_c_library_checks_its_sizes():
    """CModel.plant_advance hands three arrays to <prefix>_plant_advance, which reads as many entries as
    the robot has: an argument of another size is refused before C reads past its end."""
    from nhcodegen.errors import InputError

    m = load("diffdrive", "c")
    x, tau = np.zeros(7), np.array([0.1, 0.2])
    phys = np.array([m.PHYSICAL_DEFAULTS[n] for n in m.PHYSICAL_NAMES])
    after, rc = m.plant_advance(x, tau, phys, 1e-3, 10)
    assert rc == 0 and after[5] > 0 and np.array_equal(x, np.zeros(7))  # the caller's state is not written
    for args, what in (((x[:6], tau, phys), "state has 6 entries, expected 7"), ((x, tau[:1], phys), "tau has 1"),
                       ((x, tau, phys[:-1]), f"physical has {phys.size - 1} entries, expected {phys.size}")):
        with pytest.raises(InputError, match=rf"^plant_advance: {re.escape(what)}"):
            m.plant_advance(*args, 1e-3, 10)


def test_robot_params_the_mujoco_plant_cannot_follow_are_said(tmp_path):
    import warnings

    m = load("diffdrive", "python")
    nominal = dict(m.PHYSICAL_DEFAULTS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make_plant("diffdrive", {"kind": "mujoco"}, backend="python", base_dir=tmp_path, physical=nominal)
    heavy = {**nominal, "m_c": 2 * nominal["m_c"]}
    with pytest.warns(UserWarning, match=r"takes its masses and lengths from .*, not from \[robot_params\]: m_c = 60 "
                                         r"\(the module's 30\) leave the simulated robot as the file has it"):
        make_plant("diffdrive", {"kind": "mujoco"}, backend="python", base_dir=tmp_path, physical=heavy)


def test_a_urdf_trailer_keeps_its_body_and_rolls_on_its_wheels(tmp_path):
    """The paper's robot towing an on-axle trailer, from a URDF (tests/urdf_files.py, joints renamed to the
    shipped tractor_trailer's coordinates), the trailer's body a box and one wheel revolute with limits: the
    hitch's body is no wheel (its box stays a box), the trailer's wheels are (spheres, friction, unlimited)."""
    import sys

    import mujoco

    sys.path.insert(0, str(ROOT / "tests"))
    import urdf_files as uf

    text = (uf.trailer().replace('"right_wheel_joint"', '"theta_r"').replace('"left_wheel_joint"', '"theta_l"')
            .replace('joint name="hitch"', 'joint name="phi_1"')
            .replace('<link name="trailer">', '<link name="trailer"><collision><origin xyz="-0.5 0 0.1"/><geometry>'
                     '<box size="1.2 0.6 0.1"/></geometry></collision>', 1)
            .replace('name="trailer_left_wheel_joint" type="continuous"', 'name="trailer_left_wheel_joint" type="revolute"'))
    text = text.replace('<child link="trailer_left_wheel"/>', '<child link="trailer_left_wheel"/><limit lower="-1" '
                        'upper="1" effort="1" velocity="1"/>')
    (tmp_path / "towing.urdf").write_text(text)
    p = make_plant("tractor_trailer", {"kind": "mujoco", "model": "towing.urdf"}, backend="python", base_dir=tmp_path)
    mj = p.mj
    kind = {mj.geom(g).name: int(mj.geom_type[g]) for g in range(mj.ngeom)}
    assert kind["trailer"] == int(mujoco.mjtGeom.mjGEOM_BOX)
    assert kind["trailer_left_wheel"] == kind["trailer_right_wheel"] == int(mujoco.mjtGeom.mjGEOM_SPHERE)
    assert not mj.jnt_limited.any()
    rolling = {mj.geom(g).name for _, _, g in p.map.wheels}
    assert rolling == {"right_wheel", "left_wheel", "trailer_left_wheel", "trailer_right_wheel"}, rolling
    for g in range(mj.ngeom):
        if mj.geom(g).name == "trailer":
            assert mj.geom_friction[g][0] == 0.0  # off the ground: no wheel
