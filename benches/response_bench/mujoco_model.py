"""The MuJoCo comparator: the arm as MJCF (its mass matrix equal to peginsert's), a
``mujoco.rollout`` runner over a workload, and the mass-matrix check."""

from __future__ import annotations

from typing import Any

import numpy as np

from response_bench.workload import DT, F64, N_STEPS, SAMPLE_EVERY, Trajectories, Workload, deflection_from_q


def scara_mjcf(robot: Any, dt: float, hand_actuators: bool) -> str:
    """The arm as MJCF. Link bodies sit at their joint; each carries its mass at its COM with
    izz = its inertia about the COM (ixx = iyy = izz keeps MuJoCo's triangle inequality; only
    izz matters with all axes vertical), so MuJoCo's composite-rigid-body M equals peginsert's
    closed form. The wrist body's origin and COM are the tool point, and its frame (and that of
    the site "tool") is the hand frame H: yaw theta1 + theta2 + theta4."""
    a1, a2 = robot.link_lengths
    m1, m2, m4 = robot.masses
    r1, r2 = robot.com_distances
    i1, i2, i4 = robot.inertias
    kp, kd = robot.servo_stiffness, robot.servo_damping

    def joint(name: str, j: int) -> str:
        return (
            f'<joint name="{name}" type="hinge" axis="0 0 1" stiffness="{kp[j]!r}" '
            f'springref="0" damping="{kd[j]!r}" armature="0" frictionloss="0"/>'
        )

    def inertial(x: float, m: float, i: float) -> str:
        return f'<inertial pos="{x!r} 0 0" mass="{m!r}" diaginertia="{i!r} {i!r} {i!r}"/>'

    actuators = ""
    if hand_actuators:
        actuators = """
  <actuator>
    <general name="Fx" site="tool" gear="1 0 0 0 0 0"/>
    <general name="Fy" site="tool" gear="0 1 0 0 0 0"/>
    <general name="tau_z" site="tool" gear="0 0 0 0 0 1"/>
  </actuator>"""
    return f"""<mujoco model="peginsert-scara">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{dt!r}" integrator="RK4" gravity="0 0 0">
    <flag contact="disable" constraint="disable"/>
  </option>
  <worldbody>
    <body name="link1">
      {joint("theta1", 0)}
      {inertial(r1, m1, i1)}
      <body name="link2" pos="{a1!r} 0 0">
        {joint("theta2", 1)}
        {inertial(r2, m2, i2)}
        <body name="wrist" pos="{a2!r} 0 0">
          {joint("theta4", 2)}
          {inertial(0.0, m4, i4)}
          <site name="tool"/>
        </body>
      </body>
    </body>
  </worldbody>{actuators}
</mujoco>
"""


class MujocoRunner:
    """``mujoco.rollout`` of one frame's model over a workload, on a fixed thread count."""

    def __init__(self, mujoco: Any, robot: Any, w: Workload, frame: str, threads: int) -> None:
        from mujoco import rollout

        self.mujoco = mujoco
        hand = frame == "hand"
        base = mujoco.MjModel.from_xml_string(scara_mjcf(robot, DT, hand_actuators=hand))
        # Per-trajectory models: the servo setpoint is the joint's springref (qpos_spring).
        self.models = []
        for q0 in w.q0:
            m = base.__copy__()
            m.qpos_spring[:] = q0
            self.models.append(m)
        self.base = base
        self.threads = threads
        self.pool = rollout.Rollout(nthread=0 if threads == 1 else threads)
        self.datas = [mujoco.MjData(base) for _ in range(threads)]
        full = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
        nstate = mujoco.mj_stateSize(base, full)
        self.initial = np.zeros((w.n, nstate))
        self.initial[:, 1:4] = w.q0  # [time, qpos, qvel]; everything else absent or zero
        if hand:
            self.spec = mujoco.mjtState.mjSTATE_CTRL.value
            ctrl = w.wrench  # actuators Fx, Fy, tau_z in the site (hand) frame
        else:
            self.spec = mujoco.mjtState.mjSTATE_XFRC_APPLIED.value
            wrist = mujoco.mj_name2id(base, mujoco.mjtObj.mjOBJ_BODY, "wrist")
            xfrc = np.zeros((w.n, base.nbody, 6))
            xfrc[:, wrist, 0:2] = w.wrench[:, 0:2]  # world-frame force at the wrist COM
            xfrc[:, wrist, 5] = w.wrench[:, 2]  # torque about z
            ctrl = xfrc.reshape(w.n, -1)
        assert ctrl.shape[1] == mujoco.mj_stateSize(base, self.spec)
        # Inputs and outputs allocated once, outside the timed call.
        self.control = np.ascontiguousarray(np.broadcast_to(ctrl[:, None, :], (w.n, N_STEPS, ctrl.shape[1])))
        self.state = np.empty((w.n, N_STEPS, nstate))
        self.sensordata = np.empty((w.n, N_STEPS, 0))

    def warmup(self) -> None:
        """A short rollout through the same pool and data (first-call costs, untimed)."""
        k = min(8, len(self.models))
        self.pool.rollout(
            self.models[:k], self.datas, self.initial[:k], self.control[:k, :10], control_spec=self.spec, nstep=10
        )

    def __call__(self) -> None:
        self.pool.rollout(
            self.models,
            self.datas,
            self.initial,
            self.control,
            control_spec=self.spec,
            skip_checks=True,
            nstep=N_STEPS,
            state=self.state,
            sensordata=self.sensordata,
        )

    def trajectories(self, robot: Any, q0: F64) -> Trajectories:
        steps = np.arange(SAMPLE_EVERY, N_STEPS + 1, SAMPLE_EVERY)
        if steps[-1] != N_STEPS:
            steps = np.append(steps, N_STEPS)
        # state[:, k] is the state after k + 1 steps.
        q = np.concatenate([q0[:, None, :], self.state[:, steps - 1, 1:4]], axis=1)
        return Trajectories(q, deflection_from_q(robot, q0, q))

    def close(self) -> None:
        self.pool.close()


def mujoco_mass_matrix_error(mujoco: Any, robot: Any) -> float:
    """max |M_mujoco(q) - M_peginsert(q)| / max |M| over a few poses."""
    m = mujoco.MjModel.from_xml_string(scara_mjcf(robot, DT, hand_actuators=True))
    d = mujoco.MjData(m)
    err, scale = 0.0, 0.0
    for q in ([0.0, 0.0, 0.0], [0.3, 1.2, -0.7], [-2.0, -2.3, 2.5], [1.0, 0.5, 4.0]):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        if hasattr(d, "qM"):  # MuJoCo 3.x: mj_fullM(m, dst, qM)
            mujoco.mj_fullM(m, full, d.qM)
        else:  # MuJoCo 4: mj_fullM(m, d, dst)
            mujoco.mj_fullM(m, d, full)
        ref = np.asarray(robot.mass_matrix(q))
        err = max(err, float(np.max(np.abs(full - ref))))
        scale = max(scale, float(np.max(np.abs(ref))))
    return err / scale
