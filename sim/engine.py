"""One pybullet world that runs grasp trials on one object, one trial at a time.

The hand is fixed at the world origin (the grasp frame) and each trial places a fresh object
body at `inv(grasp)`, so trials do not share contact caches: a trial's outcome does not depend
on which trials ran before it in the same process.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_bench.sim import gripper, hand_urdf
from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.decomposition import decimated_mesh, decomposition_path
from grasp_bench.sim.objects import SimObject
from grasp_bench.sim.quiet import native_output_silenced
from grasp_bench.sim.verdict import Reason

with native_output_silenced():
    import pybullet as p
    from pybullet_utils.bullet_client import BulletClient

_OPEN = gripper.MAX_OPENING / 2.0
_CHECK_EVERY = 8  # steps between blow-up checks of the object velocity
_CLOSED_CLEARANCE = 0.01  # m: closed fingers end a trial only with the object this far away
_BULLET_BREAKING_THRESHOLD = 0.02  # Bullet's default gContactBreakingThreshold (m)
# Bullet keeps the contact breaking threshold in one global per process, read at every step:
# once a world has changed it, every world sets its own value before each of its trials.
_breaking_threshold_changed = False


def _shake(t: np.ndarray, amplitude: float, frequency: float, ramp: bool) -> tuple:
    """Position and velocity of a (optionally Hann-windowed) sine at times t (s)."""
    w = 2.0 * math.pi * frequency
    pos, vel = amplitude * np.sin(w * t), amplitude * w * np.cos(w * t)
    if ramp and len(t):
        wr = math.pi / max(float(t[-1]), 1e-9)
        win, dwin = np.sin(wr * t) ** 2, wr * np.sin(2.0 * wr * t)
        pos, vel = pos * win, vel * win + pos * dwin
    return pos, vel


def _fade_in(t: np.ndarray, pos: np.ndarray, vel: np.ndarray, ramp: float) -> tuple:
    """A trajectory (pos, vel at times t) multiplied by the linear window min(1, t / ramp)."""
    win = np.minimum(t / ramp, 1.0)
    dwin = np.where(t < ramp, 1.0 / ramp, 0.0)
    return pos * win, vel * win + pos * dwin


def early_exit_reach(obj: SimObject, config: SimConfig) -> tuple[float, float, float] | None:
    """(z_lo, z_hi, radius) of the out-of-reach test of `TrialWorld._lost`, or None when it
    does not apply (early exit off, or gravity on: a free object no longer moves straight).

    Every colliding hand piece stays within `radius` of the shake pivot, which stays on the
    grasp-frame z axis between z_lo and z_hi for the whole trial; `radius` adds the object's
    own reach about its centre of mass and the contact distance.
    """
    if not config.early_exit or any(g != 0.0 for g in config.gravity):
        return None
    meshes = gripper.gripper_meshes(gripper.MAX_OPENING)
    names = ["left_finger", "right_finger"] + (["palm"] if config.palm_collision else [])
    pivot = np.array([0.0, 0.0, config.rotation_shake_pivot_z])
    hand = max(float(np.linalg.norm(meshes[n].vertices - pivot, axis=1).max()) for n in names)
    body = float(np.linalg.norm(obj.vertices - obj.com, axis=1).max())
    low = -(config.pregrasp_offset + config.lift_distance + config.linear_shake_amplitude)
    if config.object_collision == "decimated":  # its surface lies within this of the exact one
        body += config.decimation_max_distance
    radius = hand + body + config.contact_distance + 2.0 * config.collision_margin + 0.01
    return config.rotation_shake_pivot_z + low, config.rotation_shake_pivot_z, radius


def _phase(duration: float, dt: float) -> np.ndarray:
    return np.arange(max(int(round(duration / dt)), 0)) * dt


def _phase_times(config: SimConfig) -> dict[str, np.ndarray]:
    """Sample times (s) of each trial phase, in the order `TrialWorld.trial` runs them."""
    dt = config.time_step
    durations = {
        "approach": config.pregrasp_offset / config.approach_speed,
        "close": config.close_time,
        "lift": config.lift_time,
        "linear_shake": config.linear_shake_cycles / config.linear_shake_frequency,
        "rotation_shake": config.rotation_shake_cycles / config.rotation_shake_frequency,
        "hold": config.hold_time,
    }
    return {name: _phase(duration, dt) for name, duration in durations.items()}


def full_trial_steps(config: SimConfig) -> int:
    """Physics steps of a trial that runs every phase (a success), as `TrialWorld.trial` runs them.

    With `close_settle_speed` set this is an upper bound: the closing phase may end early.

    With contact-rich steps dominating a trial's cost, this bounds the throughput per core:
    trials/s <= 1 / (full_trial_steps * seconds per step in contact).
    """
    return sum(len(t) for t in _phase_times(config).values())


class TrialWorld:
    """A DIRECT pybullet client holding the hand and the object's collision shape.

    Args:
        obj: the object; its exact triangle mesh is used as a moving collision shape.
        config: protocol parameters.
    """

    def __init__(self, obj: SimObject, config: SimConfig) -> None:
        self.obj, self.config = obj, config
        self.finger_force = config.finger_force(obj.mass)  # this trial's grip (N)
        with native_output_silenced():
            self._client = BulletClient(connection_mode=p.DIRECT)
        c = self._client
        c.setPhysicsEngineParameter(
            fixedTimeStep=config.time_step,
            numSolverIterations=config.solver_iterations,
            numSubSteps=0,
            deterministicOverlappingPairs=1,
        )
        with tempfile.TemporaryDirectory() as tmp:
            pad = ((config.pad_half_width, config.pad_length)
                   if config.finger_collision in ("pad", "spheres") else None)
            spheres = config.pad_sphere_radius if config.finger_collision == "spheres" else None
            path = hand_urdf.write_hand_urdf(Path(tmp), config.rotation_shake_pivot_z,
                                             config.finger_mass, pad, spheres)
            self.hand = c.loadURDF(str(path), useFixedBase=True)
        for link in range(-1, c.getNumJoints(self.hand)):
            c.changeDynamics(self.hand, link, linearDamping=0.0, angularDamping=0.0,
                             jointDamping=0.0, collisionMargin=config.collision_margin)
        for link in hand_urdf.FINGER_JOINTS:
            c.changeDynamics(self.hand, link, lateralFriction=config.finger_friction,
                             spinningFriction=config.spinning_friction,
                             rollingFriction=config.rolling_friction, restitution=0.0)
        # The gear keeps the fingers symmetric when only one of them touches the object.
        gear = c.createConstraint(self.hand, hand_urdf.LEFT_FINGER_JOINT, self.hand,
                                  hand_urdf.RIGHT_FINGER_JOINT, p.JOINT_GEAR, [0, 1, 0],
                                  [0, 0, 0], [0, 0, 0])
        c.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=config.gear_max_force)
        self._shape = self._object_shape()
        self.mass = config.simulation_mass(obj.mass)
        moments, axes = obj.principal_inertia()
        self._inertia_diag = (moments * (self.mass / obj.mass)).tolist()
        self._inertial_quat = Rotation.from_matrix(axes).as_quat().tolist()
        self._body: int | None = None
        self._reach = early_exit_reach(obj, config)
        self.early_exits: dict[str, int] = {"fingers_closed": 0, "out_of_reach": 0}
        """How often `early_exit` ended a trial, by criterion (diagnostics)."""

    def _object_shape(self) -> int:
        obj, c, cfg = self.obj, self._client, self.config
        vertices, faces = obj.vertices, obj.faces
        if cfg.object_collision == "decimated":
            vertices, faces = decimated_mesh(vertices, faces, cfg.decimation_faces,
                                             cfg.decimation_max_distance)
        elif cfg.object_collision != "mesh":
            # A multi-object OBJ loads as a compound of its convex hulls.
            path = decomposition_path(vertices, faces, cfg)
            return c.createCollisionShape(p.GEOM_MESH, fileName=str(path))
        # With indices, GEOM_MESH is the exact (concave) triangle mesh; Bullet collides a moving
        # one correctly against the convex hand pieces (no decomposition needed).
        return c.createCollisionShape(
            p.GEOM_MESH,
            vertices=vertices.tolist(),
            indices=faces.reshape(-1).tolist(),
            flags=p.GEOM_FORCE_CONCAVE_TRIMESH,
        )

    def lever(self, grasp: np.ndarray) -> float:
        """Distance (m) from the object's centre of mass to the finger axis through the grasp
        centre (the lever of the rotational shake).

        Args:
            grasp: (4, 4) hand pose in the object frame; its x axis is the finger axis.
        """
        axis = grasp[:3, 0]
        offset = self.obj.com - (grasp[:3, 3] + grasp[:3, 2] * gripper.GRASP_CENTER_Z)
        return math.sqrt(max(float(offset @ offset - (offset @ axis) ** 2), 0.0))

    def gyration_radius(self, grasp: np.ndarray) -> float:
        """Radius of gyration (m) of the object about the finger axis through the grasp centre.

        Args:
            grasp: (4, 4) hand pose in the object frame; its x axis is the finger axis.
        """
        axis = grasp[:3, 0]
        centre = grasp[:3, 3] + grasp[:3, 2] * gripper.GRASP_CENTER_Z
        offset = self.obj.com - centre
        lever_sq = float(offset @ offset - (offset @ axis) ** 2)
        return math.sqrt(float(axis @ self.obj.inertia @ axis) / self.obj.mass + lever_sq)

    def finger_positions(self) -> tuple[float, float]:
        """Current (left, right) finger joint positions (m; 0.04 = open)."""
        states = self._client.getJointStates(self.hand, list(hand_urdf.FINGER_JOINTS))
        return states[0][0], states[1][0]

    def close(self) -> None:
        """Disconnect the pybullet client."""
        self._client.disconnect()

    # ----------------------------------------------------------------------------------
    def _set_breaking_threshold(self) -> None:
        global _breaking_threshold_changed
        value = self.config.contact_breaking_threshold
        if value is None and not _breaking_threshold_changed:
            return
        _breaking_threshold_changed = True
        self._client.setPhysicsEngineParameter(
            contactBreakingThreshold=_BULLET_BREAKING_THRESHOLD if value is None else value)

    def _reset(self, grasp: np.ndarray) -> None:
        c, cfg = self._client, self.config
        self._set_breaking_threshold()
        if self._body is not None:
            c.removeBody(self._body)
        for joint, q in ((hand_urdf.APPROACH_JOINT, -cfg.pregrasp_offset),
                         (hand_urdf.SHAKE_JOINT, 0.0),
                         (hand_urdf.LEFT_FINGER_JOINT, _OPEN),
                         (hand_urdf.RIGHT_FINGER_JOINT, _OPEN)):
            c.resetJointState(self.hand, joint, q, 0.0)
        world_obj = np.linalg.inv(grasp)  # object frame in the (hand-fixed) grasp frame
        self._body = c.createMultiBody(
            baseMass=self.mass,
            baseCollisionShapeIndex=self._shape,
            basePosition=world_obj[:3, 3].tolist(),
            baseOrientation=Rotation.from_matrix(world_obj[:3, :3]).as_quat().tolist(),
            baseInertialFramePosition=self.obj.com.tolist(),
            baseInertialFrameOrientation=self._inertial_quat,
        )
        c.changeDynamics(self._body, -1, localInertiaDiagonal=self._inertia_diag,
                         lateralFriction=self.obj.friction,
                         spinningFriction=cfg.spinning_friction,
                         rollingFriction=cfg.rolling_friction, restitution=cfg.restitution,
                         linearDamping=0.0, angularDamping=0.0,
                         collisionMargin=cfg.collision_margin)
        if not cfg.palm_collision:
            c.setCollisionFilterPair(self._body, self.hand, -1, hand_urdf.PALM_LINK, 0)
        gravity = world_obj[:3, :3] @ np.asarray(cfg.gravity)
        c.setGravity(*gravity.tolist())

    def _run(self, slide: np.ndarray, slide_vel: np.ndarray, rot: np.ndarray,
             rot_vel: np.ndarray, finger_vel: float, settle_speed: float | None = None,
             may_exit: bool = False) -> bool | None:
        """Track the joint trajectories step by step; False when the object blew up.

        With `settle_speed`, stop early once both fingers have been slower than it for
        `config.close_settle_time` (the closing phase: nothing changes after the grip settles).
        With `may_exit` and `config.early_exit`, None as soon as the object is certainly lost
        (`_lost`): the caller returns the failure its phase's held test would give.
        """
        c, cfg = self._client, self.config
        joints = [hand_urdf.APPROACH_JOINT, hand_urdf.SHAKE_JOINT, *hand_urdf.FINGER_JOINTS]
        forces = [cfg.arm_force, cfg.arm_force, self.finger_force, self.finger_force]
        k = cfg.tracking_gain
        settle_steps = max(1, int(round(cfg.close_settle_time / cfg.time_step)))
        still = 0
        for i in range(len(slide)):
            if settle_speed is not None:
                speeds = [abs(s[1]) for s in c.getJointStates(self.hand, joints[2:])]
                still = still + 1 if max(speeds) < settle_speed else 0
                if still >= settle_steps:
                    break
            (qs, _, _, _), (qr, _, _, _) = c.getJointStates(self.hand, joints[:2])
            c.setJointMotorControlArray(
                self.hand, joints, p.VELOCITY_CONTROL,
                targetVelocities=[slide_vel[i] + k * (slide[i] - qs),
                                  rot_vel[i] + k * (rot[i] - qr), finger_vel, finger_vel],
                forces=forces,
            )
            c.stepSimulation()
            if i % _CHECK_EVERY == 0:
                if not self._stable():
                    return False
                if may_exit and cfg.early_exit and self._lost():
                    return None
        return self._stable()

    def _lost(self) -> bool:
        """Whether no later step can make the held test pass (the object is stable).

        Fully closed fingers with no part of the object within `_CLOSED_CLEARANCE` of them stay
        closed: nothing fits between them again and the finger motors push them shut. (Fingers
        closed *through* a thin object, penetrating it, are not enough: the solver can push them
        apart again, and 2 of 2000 holdout trials then held.) An object farther from the shake pivot's path than every colliding hand
        piece can reach, and moving away from it, never touches the hand again: with no gravity
        and no contact it moves in a straight line, and its distance to a segment (a convex
        set) along a line never decreases once its derivative is >= 0.
        """
        c = self._client
        opening = sum(s[0] for s in c.getJointStates(self.hand, list(hand_urdf.FINGER_JOINTS)))
        if opening < self.config.min_opening and not any(
                c.getClosestPoints(self._body, self.hand, _CLOSED_CLEARANCE, -1, link)
                for link in hand_urdf.FINGER_JOINTS):
            self.early_exits["fingers_closed"] += 1
            return True
        if self._reach is None:
            return False
        z_lo, z_hi, radius = self._reach
        pos, _ = c.getBasePositionAndOrientation(self._body)
        lin, _ = c.getBaseVelocity(self._body)
        p, v = np.asarray(pos), np.asarray(lin)
        nearest = np.array([0.0, 0.0, min(max(p[2], z_lo), z_hi)])
        away = p - nearest
        if float(np.linalg.norm(away)) > radius and float(away @ v) >= 0.0:
            self.early_exits["out_of_reach"] += 1
            return True
        return False

    def _stable(self) -> bool:
        pos, _ = self._client.getBasePositionAndOrientation(self._body)
        lin, _ = self._client.getBaseVelocity(self._body)
        return bool(np.isfinite(pos).all() and np.linalg.norm(lin) < self.config.max_object_speed)

    def _held(self) -> bool:
        """Both fingers within `contact_distance` of the object and not fully closed."""
        c, d = self._client, self.config.contact_distance
        opening = sum(s[0] for s in c.getJointStates(self.hand, list(hand_urdf.FINGER_JOINTS)))
        if opening < self.config.min_opening:
            return False
        if not self.config.pad_contact:
            return all(
                c.getClosestPoints(self._body, self.hand, d, -1, link)
                for link in hand_urdf.FINGER_JOINTS
            )
        return all(self._pad_touched(link, c.getClosestPoints(self._body, self.hand, d, -1, link))
                   for link in hand_urdf.FINGER_JOINTS)

    def _pad_touched(self, link: int, points: tuple) -> bool:
        """Whether one of `points` (getClosestPoints rows) lies on the finger's pad."""
        if not points:
            return False
        state = self._client.getLinkState(self.hand, link)
        origin, quat = np.asarray(state[4]), state[5]  # the URDF link frame in the world
        rot = Rotation.from_quat(quat).as_matrix()
        local = (np.array([row[6] for row in points]) - origin) @ rot  # (k, 3) on the finger
        if link == hand_urdf.RIGHT_FINGER_JOINT:  # its mesh is the left one turned by pi about z
            local[:, :2] *= -1.0
        cfg = self.config
        on_pad = ((np.abs(local[:, 0]) <= cfg.pad_half_width)
                  & (local[:, 2] >= gripper.FINGER_LENGTH - cfg.pad_length))
        return bool(on_pad.any())

    def trial(self, grasp: np.ndarray) -> Reason:
        """Simulate one grasp (4, 4) given in the object frame; returns the outcome.

        The pose must already be valid and pre-checked (see `precheck.PreChecker`).
        """
        cfg, dt = self.config, self.config.time_step
        self.finger_force = cfg.finger_force(self.obj.mass, self.gyration_radius(grasp))
        self._reset(grasp)
        close_vel, hold_vel = -cfg.finger_speed, -cfg.finger_speed
        times = _phase_times(cfg)

        t = times["approach"]
        s0 = -cfg.pregrasp_offset
        slide = np.minimum(s0 + cfg.approach_speed * (t + dt), 0.0)
        z = np.zeros_like(t)
        if not self._run(slide, np.full_like(t, cfg.approach_speed), z, z, cfg.finger_speed):
            return Reason.UNSTABLE

        z = np.zeros_like(times["close"])
        done = self._run(z, z, z, z, close_vel, cfg.close_settle_speed, may_exit=True)
        if done is False:
            return Reason.UNSTABLE
        if done is None or not self._held():
            return Reason.NOTHING_BETWEEN_FINGERS

        t = times["lift"]
        z = np.zeros_like(t)
        u = (t + dt) / max(cfg.lift_time, dt)
        lift = -cfg.lift_distance * 0.5 * (1.0 - np.cos(math.pi * u))
        lift_vel = -cfg.lift_distance * 0.5 * math.pi / max(cfg.lift_time, dt) * np.sin(math.pi * u)
        done = self._run(lift, lift_vel, z, z, hold_vel, may_exit=True)
        if done is False:
            return Reason.UNSTABLE
        if done is None or not self._held():
            return Reason.DROPPED_DURING_LIFT
        s_end = -cfg.lift_distance

        t = times["linear_shake"]
        z = np.zeros_like(t)
        pos, vel = _shake(t + dt, cfg.linear_shake_amplitude, cfg.linear_shake_frequency,
                          cfg.shake_ramp)
        done = self._run(s_end + pos, vel, z, z, hold_vel, may_exit=True)
        if done is False:
            return Reason.UNSTABLE
        if done is None or not self._held():
            return Reason.DROPPED_DURING_SHAKE

        t, hold = times["rotation_shake"], times["hold"]
        pos, vel = _shake(t + dt, cfg.rotation_amplitude(self.lever(grasp)),
                          cfg.rotation_shake_frequency, cfg.shake_ramp)
        if cfg.rotation_shake_ramp_time > 0:
            pos, vel = _fade_in(t + dt, pos, vel, cfg.rotation_shake_ramp_time)
        pos = np.concatenate([pos, np.zeros_like(hold)])
        vel = np.concatenate([vel, np.zeros_like(hold)])
        s = np.full_like(pos, s_end)
        done = self._run(s, np.zeros_like(pos), pos, vel, hold_vel, may_exit=True)
        if done is False:
            return Reason.UNSTABLE
        return Reason.SUCCESS if done and self._held() else Reason.DROPPED_DURING_SHAKE
