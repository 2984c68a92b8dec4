"""The MuJoCo plant: the robot as a multibody with wheels on a contact, not on a constraint.

Each interval of held inputs runs MuJoCo's own stepping loop (``mj_step`` with ``nstep``: no call back
into Python per physics step). After each interval the plant checks MuJoCo's instability warnings
(MuJoCo resets a model whose accelerations blow up to its initial pose and goes on; here that is a
PlantDiverged naming the time) and, every SAMPLE_PERIOD, samples each wheel's slip: the velocity of
the wheel's material point at each of its contacts (MuJoCo's contact points), along the wheel's
heading (longitudinal) and along its axle (lateral); rolling without slip makes both zero. It also
samples the residual of q_dot = S(q) nu (eq. 4) with MuJoCo's q_dot, the constraint the model plant
satisfies exactly.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from nhcodegen.errors import PlantDiverged
from nhcodegen.runtime.plants.held import held_inputs
from nhcodegen.runtime.plants.mujoco_model import joint_mapping, load_model
from nhcodegen.runtime.plants.table import PlantSpec

_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQPOS,
             mujoco.mjtWarning.mjWARN_BADCTRL)
_SETTLE = 0.3  # s of standing still at construction: the chassis's height on its contacts
SAMPLE_PERIOD = 0.01  # s between slip samples (at the end of an interval): 100 Hz, cheap beside the physics


def _maximum(a: float, b: float) -> float:
    """np.maximum of two floats: NaN from either side (Python's max drops a NaN second argument)."""
    return a if a != a or a >= b else b


class MujocoPlant:
    """The MuJoCo model of ``path`` for module ``m`` with the contact settings of ``spec``."""

    kind = "mujoco"

    def __init__(self, m, physical: np.ndarray, spec: PlantSpec, path: Path, src: str = "<object>") -> None:
        self.m, self.physical, self.spec, self.path = m, np.asarray(physical, dtype=float), spec, Path(path)
        self.mj = mj = load_model(self.path, m, src)
        self.map = joint_mapping(mj, m, self.physical, src)
        mj.opt.timestep = spec.timestep
        mj.geom_solref[:] = spec.solref  # one contact stiffness for every pair
        ground = self.map.ground
        wheel_geoms = {g for _, _, g in self.map.wheels}
        for g in range(mj.ngeom):
            if g == ground or not mj.geom_contype[g] | mj.geom_conaffinity[g]:
                continue
            mj.geom_priority[g] = 1  # this geom's settings, not a mix with the ground's, make the contact
            if g in wheel_geoms:
                mj.geom_friction[g] = (spec.friction, 0.0, 0.0)
                mj.geom_condim[g] = 3
            else:  # a caster: carries weight, no friction
                mj.geom_friction[g] = (0.0, 0.0, 0.0)
                mj.geom_condim[g] = 1
        self.d = mujoco.MjData(mj)
        self.n_q = len(m.Q_NAMES)
        self._nu_index = list(m.NU_INDEX)
        self._qpos0 = self._settled()
        self._t = 0.0
        self.reset(np.zeros(self.n_q), np.zeros(len(m.NU_NAMES)))

    def _settled(self) -> np.ndarray:
        """qpos after standing still with zero inputs for _SETTLE s (the free joints' rest values)."""
        d = self.d
        mujoco.mj_resetData(self.mj, d)
        mujoco.mj_step(self.mj, d, nstep=max(1, round(_SETTLE / self.mj.opt.timestep)))
        return d.qpos.copy()

    def reset(self, q0, nu0) -> None:
        q0, nu0 = np.asarray(q0, dtype=float).ravel(), np.asarray(nu0, dtype=float).ravel()
        if q0.shape != (self.n_q,) or nu0.shape != (len(self.m.NU_NAMES),):
            raise ValueError(f"plant reset: q0 and nu0 need {self.n_q} and {len(self.m.NU_NAMES)} entries "
                             f"(Q_NAMES, NU_NAMES), got {q0.size} and {nu0.size}")
        d = self.d
        mujoco.mj_resetData(self.mj, d)
        d.qpos[:] = self._qpos0
        d.qpos[self.map.qpos] = q0
        d.qvel[self.map.qvel] = np.atleast_2d(self.m.S(q0, self.physical)) @ nu0  # eq. 4
        mujoco.mj_forward(self.mj, d)
        self._t = 0.0
        self._steps = 0
        self._messages: list[str] = []
        self._warned = [int(d.warning[w].number) for w in _WARNINGS]
        n = len(self.map.wheels)
        self._slip_max = np.zeros((n, 2))
        self._slip_sq = np.zeros((n, 2))
        self._velocity = np.zeros(6)
        self._samples = 0
        self._residual_max = 0.0
        self._next_sample = 0.0

    def advance(self, tau, duration: float) -> None:
        """MuJoCo steps of equal length h <= timestep covering ``duration``, tau held (one mj_step call)."""
        tau = held_inputs(self.m, tau, duration)
        n = max(1, math.ceil(duration / self.spec.timestep - 1e-9))
        mj, d = self.mj, self.d
        mj.opt.timestep = duration / n
        if self.map.actuators is not None:
            d.ctrl[self.map.actuators] = tau
        else:
            d.qfrc_applied[:] = 0.0
            np.add.at(d.qfrc_applied, self.map.tau_dofs, self.map.tau_gains * tau)
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(self._messages.append)  # MuJoCo's own report: no stderr, no MUJOCO_LOG.TXT
        try:
            mujoco.mj_step(mj, d, nstep=n)
        finally:
            mujoco.set_mju_user_warning(previous)
        self._check(tau, duration)
        self._t += duration
        self._steps += n
        if self._t >= self._next_sample - 1e-12:
            self._sample()
            self._next_sample = self._t + SAMPLE_PERIOD

    def _check(self, tau, duration: float) -> None:
        """PlantDiverged on an instability warning or a non-finite state within the last interval."""
        d = self.d
        now = [int(d.warning[w].number) for w in _WARNINGS]
        hit = [w for w, a, b in zip(_WARNINGS, self._warned, now, strict=True) if b > a]
        if hit:
            what = mujoco.mjtWarning(hit[0]).name.removeprefix("mjWARN_")
            raise PlantDiverged(self._t, f"MuJoCo reported an instability ({what}) within the {duration:g} s after "
                                         f"it, with inputs {', '.join(f'{v:.3g}' for v in tau)} (timestep "
                                         f"{self.spec.timestep:g} s, solref {self.spec.solref[0]:g} s)")
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            raise PlantDiverged(self._t, f"the MuJoCo state became non-finite within the {duration:g} s after it")

    def _sample(self) -> None:
        """Slip at each wheel contact and the residual of q_dot = S(q) nu, now: in floats over a few contacts
        (numpy's cost per call made this a fifth of a run), with numpy's arithmetic, so the same bits."""
        mj, d = self.mj, self.d
        res = self._velocity
        n = d.ncon
        pairs, points = d.contact.geom[:n], d.contact.pos[:n]
        for k, (_, jnt, g) in enumerate(self.map.wheels):
            touching = np.flatnonzero((pairs[:, 0] == g) | (pairs[:, 1] == g)).tolist()
            if not touching:  # off the ground: no contact to slip at
                continue
            ax, ay, _ = d.xaxis[jnt].tolist()  # the axle, flattened onto the ground
            na = math.sqrt(ax * ax + ay * ay)  # np.linalg.norm's arithmetic (hypot rounds otherwise)
            if na < 1e-9:
                continue
            lx, ly = ax / na, ay / na  # lateral; the heading is (-ly, lx, 0)
            mujoco.mj_objectVelocity(mj, d, mujoco.mjtObj.mjOBJ_GEOM, g, res, 0)  # (angular, linear), world frame
            wx, wy, wz, vx, vy, _ = res.tolist()
            cx, cy, cz = d.geom_xpos[g].tolist()
            peak, square = self._slip_max[k], self._slip_sq[k]
            for c in touching:  # the wheel's material point at each of its contacts: v + w x r
                px, py, pz = points[c].tolist()
                rx, ry, rz = px - cx, py - cy, pz - cz
                ux, uy = vx + (wy * rz - wz * ry), vy + (wz * rx - wx * rz)
                along, across = abs(ux * -ly + uy * lx), abs(ux * lx + uy * ly)
                peak[0], peak[1] = _maximum(peak[0], along), _maximum(peak[1], across)
                square[0] += along * along / len(touching)
                square[1] += across * across / len(touching)
        self._samples += 1
        q, nu = self.state()
        q_dot = d.qvel[self.map.qvel]
        r = float(np.max(np.abs(q_dot - np.atleast_2d(self.m.S(q, self.physical)) @ nu)))
        self._residual_max = max(self._residual_max, r)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, nu): q from the joints of Q_NAMES; nu = q_dot[NU_INDEX], or least squares of q_dot = S(q) nu."""
        d = self.d
        q = d.qpos[self.map.qpos].copy()
        q_dot = d.qvel[self.map.qvel]
        if self._nu_index:
            return q, q_dot[self._nu_index].copy()
        S = np.atleast_2d(self.m.S(q, self.physical))
        return q, np.linalg.lstsq(S, q_dot, rcond=None)[0]

    @property
    def t(self) -> float:
        return self._t

    def diagnostics(self) -> dict:
        """The plant's settings, the wheels' slip (m/s; largest and RMS over the samples, taken at the end of
        an interval of held inputs at most every SAMPLE_PERIOD) and the largest residual of q_dot = S(q) nu."""
        n = max(self._samples, 1)
        slip = {}
        for k, (c, _, g) in enumerate(self.map.wheels):
            name = mujoco.mj_id2name(self.mj, mujoco.mjtObj.mjOBJ_GEOM, g) or c
            rms = np.sqrt(self._slip_sq[k] / n)
            slip[name] = {"longitudinal_max": float(self._slip_max[k, 0]), "longitudinal_rms": float(rms[0]),
                          "lateral_max": float(self._slip_max[k, 1]), "lateral_rms": float(rms[1])}
        return {"plant": self.kind, "model": self.path.name, "timestep": self.spec.timestep,
                "solref": list(self.spec.solref), "friction": self.spec.friction, "steps": self._steps,
                "slip": slip, "slip_samples": self._samples, "no_slip_residual_max": self._residual_max}
