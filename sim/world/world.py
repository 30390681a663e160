"""The simulated corridor world: pymunk physics, social-force pedestrians, robot, sensors.

One control step (``World.step``) = ``physics_substeps`` sub-steps of h = dt / substeps.
Each sub-step:

1. social force on every pedestrian from the state after the previous sub-step
   (positions and post-contact velocities read from pymunk), the robot being an obstacle
   point (impassive pedestrians), with the SFM agent radius ``social_force.agent_radius``
   in the obstacle term (the body, ``ped_radius``, is what collides and what the lidar sees); ``v <- cap(v + F h)`` is written into the bodies;
   a pedestrian still waiting (t < phase_s) has desired speed 0 (it stands);
2. the robot ramps its body velocity towards the command (``robot.DiffDriveRobot``);
3. ``space.step(h)`` integrates and solves the contacts (walls, pedestrians, robot);
4. a walking pedestrian within the goal radius of its waypoint switches to the next one
   (cyclically).

Then the sensors: odometry every step, lidar and detections at their rates
(``sensors`` docstring). Walls are thick static pymunk segments whose inner faces are
exactly the corridor rectangle ``[0, L] x [0, W]`` (so nothing can tunnel through and the
lidar sees the map's geometry).

Randomness: the generator given to ``World`` is split (``Generator.spawn``) into four
independent streams — scenario jitter, odometry, lidar, detections — so a change of one
sensor's rate leaves the others' noise unchanged. ``reset()`` rebuilds the same episode
(same jittered starts, same sensor noise sequence): a World is one (config, seed) episode.
pymunk is deterministic for identical call sequences, so same config + seed gives
bitwise-identical trajectories.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List

import numpy as np
import pymunk
import pymunk.batch as pb
from numba import njit

from ducct.messages import CorridorMap, PedestrianPrior, SensorFrame
from sim.world.robot import DiffDriveRobot, RobotConfig
from sim.world.scenario import ScenarioConfig, sample_pedestrians
from sim.world.sensors import (
    DetectionConfig,
    Lidar,
    LidarConfig,
    OdometryConfig,
    PedestrianDetector,
    WheelOdometry,
    rate_period_steps,
)
from sim.world.social_force import SocialForceConfig, _mean_aggregation, force_params, substep_rows

# pymunk collision categories
CAT_WALL = 0b0001
CAT_PED = 0b0010
CAT_ROBOT = 0b0100
CAT_LIDAR = 0b1000


@dataclass
class WorldConfig:
    corridor_length: float = 40.0  # [m] along x
    corridor_width: float = 6.0  # [m] along y
    dt: float = 0.05  # control period [s] (20 Hz)
    physics_substeps: int = 10
    robot_start: List[float] = field(default_factory=lambda: [2.0, 3.0, 0.0])  # x, y, yaw
    goal: List[float] = field(default_factory=lambda: [38.0, 3.0])
    ped_radius: float = 0.25  # physical body radius [m]: pymunk shape, lidar, body contact (docs/pedestrians.md)
    ped_mass: float = 70.0  # [kg]
    wall_thickness: float = 1.0  # [m], the static segments' diameter, outside the corridor
    collision_slop: float = 0.002  # pymunk allowed overlap [m] (pymunk's default 0.1 is for pixels)
    solver_iterations: int = 10
    robot: RobotConfig = field(default_factory=RobotConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    social_force: SocialForceConfig = field(default_factory=SocialForceConfig)


@dataclass
class Truth:
    """Ground truth after the latest step (never handed to ``ducct``)."""

    t: float
    robot_pose: np.ndarray  # (3,) x, y, yaw (map)
    robot_twist: np.ndarray  # (2,) forward speed, yaw rate of the body
    ped_ids: np.ndarray  # (N,) int
    ped_pos: np.ndarray  # (N, 2)
    ped_vel: np.ndarray  # (N, 2)
    ped_goal_idx: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # (N,) current waypoint


class _BodyIO:
    """Batched reads and writes of every dynamic body's state (pymunk.batch).

    One read is (B, 6) rows angle, x, y, vx, vy, omega in pymunk's native body order;
    ``ped_rows`` / ``robot_row`` index it. Writes set velocity and angular velocity of
    all bodies at once from a (B, 3) array in the same order. The same doubles as the
    per-body properties, at one C call instead of 2 B Python property calls.
    """

    READ = pb.BodyFields.BODY_ID | pb.BodyFields.ANGLE | pb.BodyFields.POSITION | pb.BodyFields.VELOCITY \
        | pb.BodyFields.ANGULAR_VELOCITY
    WRITE = pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY

    def __init__(self, space: pymunk.Space, peds: list[pymunk.Body], robot: pymunk.Body) -> None:
        self.space = space
        self._buf = pb.Buffer()
        self._out = pb.Buffer()
        pb.get_space_bodies(space, self.READ, self._buf)
        ids = np.frombuffer(self._buf.int_buf(), dtype=np.int64)
        row = {int(i): k for k, i in enumerate(ids)}
        self.ped_rows = np.array([row[b.id] for b in peds], dtype=int)
        self.robot_row = row[robot.id]
        self.n_bodies = len(ids)

    def read(self) -> np.ndarray:
        self._buf.clear()
        pb.get_space_bodies(self.space, self.READ, self._buf)
        return np.frombuffer(self._buf.float_buf(), dtype=np.float64).reshape(self.n_bodies, 6).copy()

    def write_velocities(self, vel: np.ndarray) -> None:
        """vel (B, 3): vx, vy, omega per body in native order."""
        self._out.set_float_buf(np.ascontiguousarray(vel, dtype=np.float64).reshape(-1))
        pb.set_space_bodies(self.space, self.WRITE, self._out)


@njit(cache=True, nogil=True)
def _pedestrian_inputs(state, ped_rows, wp, goal_idx, phase, speed, t):
    """From the bodies' state (B, 6: angle, x, y, vx, vy, omega): the pedestrians' positions,
    velocities, current waypoints (N, 2) and desired speeds (N,) (0 before their start
    phase) at time t, in one compiled pass instead of a dozen small numpy ops."""
    n = ped_rows.shape[0]
    pos, vel, goals, v0 = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    for i in range(n):
        b = ped_rows[i]
        pos[i, 0], pos[i, 1], vel[i, 0], vel[i, 1] = state[b, 1], state[b, 2], state[b, 3], state[b, 4]
        goals[i, 0], goals[i, 1] = wp[i, goal_idx[i], 0], wp[i, goal_idx[i], 1]
        v0[i] = speed[i] if t >= phase[i] else 0.0
    return pos, vel, goals, v0


@njit(cache=True, nogil=True)
def _pedestrian_substep(state, ped_rows, robot_row, wp, goal_idx, phase, speed, t, walls, radius, prm, mean, h, cap,
                        vel_out):
    """The pedestrians' velocities after one sub-step (``substep_rows`` of their inputs at
    time t) into vel_out[ped_rows, :2]: one compiled call per sub-step."""
    pos, vel, goals, v0 = _pedestrian_inputs(state, ped_rows, wp, goal_idx, phase, speed, t)
    new = substep_rows(pos, vel, goals, v0, walls, state[robot_row, 1:3], radius, prm, mean, h, cap)
    for i in range(ped_rows.shape[0]):
        vel_out[ped_rows[i], 0], vel_out[ped_rows[i], 1] = new[i, 0], new[i, 1]


@njit(cache=True, nogil=True)
def _advance_waypoints(state, ped_rows, wp, goal_idx, n_wp, phase, t, r2):
    """goal_idx (N,) in place: the next waypoint (cyclic) for each pedestrian within
    sqrt(r2) of its current one at time t, once past its start phase."""
    for i in range(ped_rows.shape[0]):
        b, g = ped_rows[i], goal_idx[i]
        dx, dy = state[b, 1] - wp[i, g, 0], state[b, 2] - wp[i, g, 1]
        if dx * dx + dy * dy <= r2 and t >= phase[i]:
            goal_idx[i] = (g + 1) % n_wp[i]


class World:
    """One episode of the corridor world for a (WorldConfig, ScenarioConfig, seed)."""

    def __init__(self, cfg: WorldConfig, scenario: ScenarioConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.scenario = scenario
        if cfg.physics_substeps < 1:
            raise ValueError("physics_substeps must be >= 1")
        r_scn, r_odo, r_lid, r_det = rng.spawn(4)
        self._seeds = [np.random.SeedSequence(int(g.integers(0, 2**63))) for g in (r_odo, r_lid, r_det)]
        self._map = CorridorMap.rectangle(cfg.corridor_length, cfg.corridor_width)
        self._walls64 = np.ascontiguousarray(np.asarray(self._map.walls, dtype=np.float64).reshape(-1, 4))
        self._peds = sample_pedestrians(
            scenario,
            r_scn,
            cfg.corridor_length,
            cfg.corridor_width,
            cfg.ped_radius,
            max_speed=cfg.social_force.max_speed,
            nominal_speed=cfg.social_force.nominal_speed,
        )
        self._lidar_period = rate_period_steps(cfg.lidar.rate_hz, cfg.dt)
        self._det_period = rate_period_steps(cfg.detection.rate_hz, cfg.dt)
        self._build()

    # ------------------------------------------------------------------ properties
    @property
    def dt(self) -> float:
        return float(self.cfg.dt)

    @property
    def map(self) -> CorridorMap:
        return self._map

    @property
    def goal(self) -> np.ndarray:
        return np.asarray(self.cfg.goal, dtype=float)

    @property
    def priors(self) -> list[PedestrianPrior]:
        """Each pedestrian's waypoint route (no current-waypoint index)."""
        return [PedestrianPrior(id=p.id, waypoints=p.waypoints.copy(), cyclic=True) for p in self._peds]

    @property
    def n_pedestrians(self) -> int:
        return len(self._peds)

    @property
    def t(self) -> float:
        return self._step_idx * self.dt

    @property
    def truth(self) -> Truth:
        """The true state now. One object per state: built on the first read after
        ``step()`` / ``reset()`` and shared by every later reader until the next one (the
        episode, the viewer and the metrics read it several times a step). Its arrays are
        read-only, so no reader can change what another sees; copy to modify."""
        if self._truth is None:
            pos, vel = self._ped_state()
            truth = Truth(
                t=self.t,
                robot_pose=self.robot.pose,
                robot_twist=self.robot.twist,
                ped_ids=self._ids.copy(),
                ped_pos=pos,
                ped_vel=vel,
                ped_goal_idx=self._goal_idx.copy(),
            )
            for a in (truth.robot_pose, truth.robot_twist, truth.ped_ids, truth.ped_pos, truth.ped_vel,
                      truth.ped_goal_idx):
                a.flags.writeable = False
            self._truth = truth
        return self._truth

    # ------------------------------------------------------------------ building
    def _build(self) -> None:
        cfg = self.cfg
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.damping = 1.0
        space.collision_slop = cfg.collision_slop
        space.iterations = cfg.solver_iterations
        L, W, R = cfg.corridor_length, cfg.corridor_width, 0.5 * cfg.wall_thickness
        wall_filter = pymunk.ShapeFilter(categories=CAT_WALL)
        # thick segments offset outwards by R: inner faces at y=0, y=W, x=0, x=L exactly
        for a, b in [
            ((-R, -R), (L + R, -R)),
            ((L + R, -R), (L + R, W + R)),
            ((L + R, W + R), (-R, W + R)),
            ((-R, W + R), (-R, -R)),
        ]:
            seg = pymunk.Segment(space.static_body, a, b, R)
            seg.friction = 0.0
            seg.elasticity = 0.0
            seg.filter = wall_filter
            space.add(seg)
        self._shape_label: dict[pymunk.Shape, object] = {s: "wall" for s in space.shapes}

        ped_filter = pymunk.ShapeFilter(categories=CAT_PED)
        self._bodies: list[pymunk.Body] = []
        for p in self._peds:
            body = pymunk.Body(cfg.ped_mass, float("inf"))
            body.position = (float(p.start[0]), float(p.start[1]))
            shape = pymunk.Circle(body, cfg.ped_radius)
            shape.friction = 0.0
            shape.elasticity = 0.0
            shape.filter = ped_filter
            space.add(body, shape)
            self._bodies.append(body)
            self._shape_label[shape] = p.id
        self._ids = np.array([p.id for p in self._peds], dtype=int)
        self._speed = np.array([p.speed for p in self._peds], dtype=float)
        self._phase = np.array([p.phase_s for p in self._peds], dtype=float)
        sf = cfg.social_force  # the speed cap per pedestrian, fixed for the episode
        self._cap = self._speed if sf.speed_cap == "desired" else np.full(len(self._peds), float(sf.max_speed))
        self._sf_prm, self._sf_mean = force_params(sf), _mean_aggregation(sf)  # the sub-steps' force constants
        self._goal_idx = np.zeros(len(self._peds), dtype=int)
        self._n_wp = np.array([p.waypoints.shape[0] for p in self._peds], dtype=int)
        M = int(self._n_wp.max()) if len(self._peds) else 1
        self._wp = np.zeros((len(self._peds), M, 2))
        for i, p in enumerate(self._peds):
            self._wp[i, : p.waypoints.shape[0]] = p.waypoints

        self.robot = DiffDriveRobot(
            space, cfg.robot, np.asarray(cfg.robot_start, float), pymunk.ShapeFilter(categories=CAT_ROBOT)
        )
        self.space = space
        self._io = _BodyIO(space, self._bodies, self.robot.body)
        s_odo, s_lid, s_det = (np.random.default_rng(s) for s in self._seeds)
        self.odometry = WheelOdometry(cfg.odometry, np.asarray(cfg.robot_start, float), s_odo)
        self.lidar = Lidar(cfg.lidar, self._map.walls, s_lid)
        self.detector = PedestrianDetector(cfg.detection, s_det)
        self._step_idx = 0
        self._truth: Truth | None = None  # World.truth of this state, built on its first read
        self.robot_contacts: set = set()  # what the robot body touched during the last step
        self.robot_contact_steps = 0  # control steps with any robot contact so far
        self.last_true_twist = np.zeros(2)  # wheel-true (v, w) of the last step

    def reset(self) -> SensorFrame:
        """Rebuild the episode's initial state; returns the sensor frame at t = 0."""
        self._build()
        return self._sense()

    # ------------------------------------------------------------------ stepping
    def _ped_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Pedestrian positions and velocities (N, 2), (N, 2) from pymunk."""
        state = self._io.read()
        return state[self._io.ped_rows, 1:3], state[self._io.ped_rows, 3:5]

    def _collect_contact(self, arb: pymunk.Arbiter) -> None:
        for s in arb.shapes:
            if s is not self.robot.shape:
                self.robot_contacts.add(self._shape_label.get(s, "other"))

    def step(self, cmd: np.ndarray) -> SensorFrame:
        """Apply the velocity command (v [m/s], omega [rad/s]) for one control period."""
        cfg = self.cfg
        sf = cfg.social_force
        h = self.dt / cfg.physics_substeps
        self._truth = None  # the state moves on
        self.robot.set_command(cmd)
        self.robot_contacts = set()
        n = len(self._bodies)
        walls = self._walls64
        radius, prm, mean = float(sf.agent_radius), self._sf_prm, self._sf_mean
        io, r = self._io, self._io.robot_row
        fwd = 0.0
        t0 = self.t
        a0 = self.robot.body.angle
        state = io.read()  # (B, 6): angle, x, y, vx, vy, omega per body
        for k in range(cfg.physics_substeps):
            t_sub = t0 + k * h
            vel_out = state[:, 3:6].copy()
            if n:
                _pedestrian_substep(state, io.ped_rows, r, self._wp, self._goal_idx, self._phase, self._speed, t_sub,
                                    walls, radius, prm, mean, h, self._cap, vel_out)
            vel_out[r] = self.robot.drive(h, state[r, 3:5], state[r, 0], state[r, 5])
            io.write_velocities(vel_out)
            self.space.step(h)
            before = state[r]
            state = io.read()
            mid = 0.5 * (before[0] + state[r, 0])
            fwd += (state[r, 1] - before[1]) * math.cos(mid) + (state[r, 2] - before[2]) * math.sin(mid)
            self.robot.body.each_arbiter(self._collect_contact)
            if n:  # a pedestrian within goal_radius of its waypoint (once walking) heads for the next
                _advance_waypoints(state, io.ped_rows, self._wp, self._goal_idx, self._n_wp, self._phase,
                                   t_sub + h, sf.goal_radius**2)
        self._step_idx += 1
        if self.robot_contacts:
            self.robot_contact_steps += 1
        v_true = fwd / self.dt
        w_true = (self.robot.body.angle - a0) / self.dt
        self.last_true_twist = np.array([v_true, w_true])
        self.odometry.update(v_true, w_true, self.dt)
        return self._sense()

    def _sense(self) -> SensorFrame:
        t = self.t
        pose = self.robot.pose
        scan = None
        pos = self._ped_state()[0] if self._bodies else np.zeros((0, 2))
        if self._step_idx % self._lidar_period == 0:
            scan = self.lidar.scan(pose, t, pos, self.cfg.ped_radius)
        if self._step_idx % self._det_period == 0:
            det = self.detector.detect(pose[:2], self._ids, pos, t)
        else:
            det = self.detector.empty(t)
        return SensorFrame(odometry=self.odometry.message(t), scan=scan, detections=det)
