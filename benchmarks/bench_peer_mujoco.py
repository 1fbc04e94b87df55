"""MuJoCo side by side: the same arm, the same controller, MuJoCo's soft frictionloss against the exact plant.

Mapping (documented in RESULTS.md): hinges about z in a horizontal plane (gravity along −z does no work);
link 1 of length l1 = 0.3 m with its centre of mass at r1 = 0.15 m, link 2 with r2 = 0.15 m;
m2 = c3 / (l1 r2), I2 = c2 − m2 r2², m1 = 1 kg, I1 = c1 − m1 r1² − m2 l1² (z-inertias about the centres of mass);
joint damping = b_i, frictionloss = F_i, armature 0; one motor (gear 1) on joint 1; timestep 1 ms.
"""

from __future__ import annotations

import math
import time

import numpy as np
from common import ARM, PAPER_GOAL, PAPER_START, ROOT, table

from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.drive import simulate_torques
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.planning.rollout import rollout

L1, R1, R2, M1 = 0.3, 0.15, 0.15, 1.0


def mapping():
    m2 = ARM.c3 / (L1 * R2)
    i2 = ARM.c2 - m2 * R2 * R2
    i1 = ARM.c1 - M1 * R1 * R1 - m2 * L1 * L1
    return m2, i1, i2


def mjcf(noslip: int, dt: float = 1e-3) -> str:
    m2, i1, i2 = mapping()
    return f"""
<mujoco model="underact2r">
  <option timestep="{dt}" gravity="0 0 -9.81" noslip_iterations="{noslip}"/>
  <worldbody>
    <body name="link1">
      <joint name="joint1" type="hinge" axis="0 0 1" damping="{ARM.b1}" frictionloss="{ARM.F1}" armature="0"/>
      <inertial pos="{R1} 0 0" mass="{M1}" diaginertia="{i1} {i1} {i1}"/>
      <body name="link2" pos="{L1} 0 0">
        <joint name="joint2" type="hinge" axis="0 0 1" damping="{ARM.b2}" frictionloss="{ARM.F2}" armature="0"/>
        <inertial pos="{R2} 0 0" mass="{m2}" diaginertia="{i2} {i2} {i2}"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="joint1" gear="1"/></actuator>
</mujoco>"""


class MujocoPlant:
    """The StickSlipPlant interface (x, t, step) over a MuJoCo model."""

    def __init__(self, q, noslip: int = 0, dt: float = 1e-3):
        import mujoco

        self.mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(mjcf(noslip, dt))
        self.data = mujoco.MjData(self.model)
        self.data.qpos[:] = q
        mujoco.mj_forward(self.model, self.data)
        self.dt = dt
        self.t = 0.0

    @property
    def x(self):
        d = self.data
        return (float(d.qpos[0]), float(d.qpos[1]), float(d.qvel[0]), float(d.qvel[1]))

    def step(self, tau: float, dt: float):
        self.data.ctrl[0] = tau
        n = max(1, round(dt / self.dt))
        for _ in range(n):
            self.mj.mj_step(self.model, self.data)
        self.t += dt
        return self.x


def check_inertia() -> float:
    """Largest relative error of MuJoCo's joint-space inertia against M(q) from c1..c3, over q2."""
    import mujoco

    from underact2r_ros.core.model import mass_matrix

    worst = 0.0
    for q2 in np.linspace(-3.0, 3.0, 13):
        p = MujocoPlant((0.0, q2))
        M = np.zeros((2, 2))
        mujoco.mj_fullM(p.model, p.data, M)
        m11, m12, m22 = mass_matrix(ARM, q2)
        ref = np.array([[m11, m12], [m12, m22]])
        worst = max(worst, float(np.max(np.abs(M - ref) / np.abs(ref).max())))
    return worst


def drift_during_hold(traj) -> float:
    """Largest |q2 − q2 at the start of Stage 2| during Stage 2 (rad): link 2 must not move there."""
    st = np.array(traj.stage)
    idx = np.where(st == "STAGE2")[0]
    if len(idx) == 0:
        return float("nan")
    q2 = traj.x[idx, 1]
    return float(np.max(np.abs(q2 - q2[0])))


def scenario(quick: bool) -> str:
    rows = []
    for law in ("paper", "bhat_bernstein"):
        plants = [("exact stick–slip", lambda: StickSlipPlant(ARM, PAPER_START, max_substep=5e-4)),
                  ("MuJoCo defaults", lambda: MujocoPlant(PAPER_START, 0)),
                  ("MuJoCo noslip_iterations=10", lambda: MujocoPlant(PAPER_START, 10))]
        for name, make in plants:
            plant = make()
            t0 = time.perf_counter()
            pred = rollout(plant, TwoStageController(ARM, ControllerSettings(law=law)), PAPER_GOAL, 1000.0,
                           t_max=60.0)
            wall = time.perf_counter() - t0
            o = pred.outcome
            x = plant.x
            e1 = abs(math.remainder(x[0] - PAPER_GOAL[0], 2 * math.pi))
            e2 = abs(math.remainder(x[1] - PAPER_GOAL[1], 2 * math.pi))
            sim = pred.trajectory.t[-1] - pred.trajectory.t[0]
            rows.append((law, name, o.outcome, drift_during_hold(pred.trajectory), e1, e2, wall / max(sim, 1e-9),
                         (o.reason or "")[:50]))
    return table(["law", "plant", "outcome", "link-2 drift in Stage 2, rad", "final |e q1|", "final |e q2|",
                  "wall s per sim s", "reason"], rows)


def open_loop(quick: bool) -> str:
    d = np.genfromtxt(ROOT / "test" / "data" / "open_loop_public.csv", delimiter=",", names=True)
    ref = np.column_stack([d["q1"], d["q2"]])
    q0 = (d["q1"][0], d["q2"][0])
    rows = []
    t0 = time.perf_counter()
    ours = simulate_torques(ARM, q0, d["t"], d["tau"])
    rows.append(("exact stick–slip", float(np.max(np.abs(ours[:, :2] - ref))), (time.perf_counter() - t0) / 8.0,
                 _hold_drift(ours, ref)))
    for noslip in (0, 10):
        for dt in (1e-3, 1e-4):
            p = MujocoPlant(q0, noslip, dt)
            out = np.empty((len(d), 4))
            t0 = time.perf_counter()
            for k in range(len(d)):
                out[k] = p.x
                if k + 1 < len(d):
                    p.step(d["tau"][k], d["t"][k + 1] - d["t"][k])
            rows.append((f"MuJoCo noslip={noslip}, dt={dt * 1e3:g} ms", float(np.max(np.abs(out[:, :2] - ref))),
                         (time.perf_counter() - t0) / 8.0, _hold_drift(out, ref)))
    return table(["plant", "max |q − reference|, rad", "wall s per sim s",
                  "largest drift while the reference is stuck, rad"], rows)


def _hold_drift(out, ref) -> float:
    """Over the reference's stuck intervals of either joint: the largest motion of that joint in `out`."""
    worst = 0.0
    for j in (0, 1):
        still = np.diff(ref[:, j]) == 0.0
        k = 0
        n = len(still)
        while k < n:
            if still[k]:
                s = k
                while k < n and still[k]:
                    k += 1
                worst = max(worst, float(np.max(np.abs(out[s:k + 1, j] - out[s, j]))))
            k += 1
    return worst


def run(quick: bool) -> str:
    try:
        import mujoco
    except ImportError:
        return "(skipped: pip install mujoco, or the `bench` extra)"
    m2, i1, i2 = mapping()
    head = (f"MuJoCo {mujoco.__version__}. Mapping: l1 = {L1} m, r1 = {R1} m, r2 = {R2} m, m1 = {M1} kg, "
            f"m2 = c3/(l1 r2) = {m2:.4f} kg, I1 = {i1:.5f}, I2 = {i2:.5f} kg m² (about the centres of mass, z); "
            f"damping = b_i, frictionloss = F_i; motor on joint 1. Joint-space inertia matches M(q) to "
            f"{check_inertia():.1e} (relative).")
    return "\n\n".join([head,
                        "### Paper's scenario at 1 kHz, same controller\n\n" + scenario(quick),
                        "### The open-loop profile of the plant cross-check (8 s)\n\n" + open_loop(quick)])


if __name__ == "__main__":
    import sys

    from common import machine_info

    print(f"Machine: {machine_info()}\n")
    print(run("--quick" in sys.argv))
