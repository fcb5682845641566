"""Orchestration only: Observation -> PointCloud -> GraspSet -> ranked -> PickPlan.

``Pipeline`` is built from a ``PipelineConfig`` (``configs/pipeline.toml`` plus ``--set``
overrides) and owns the robot model, the generator, the ranker and the planner. It does
not know whether the hardware is simulated; ``graspapp.execution.trial.run_trial`` runs it in the
PyBullet cell.

Example::

    pipe = Pipeline(load_config(PipelineConfig, "configs/pipeline.toml"))
    proposal = pipe.propose(observation, seed=0)          # perception + generation + ranking
    outcome = pipe.plan(q_now, proposal, place_position, support_z, seed=0)
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from graspapp.errors import ConfigError, InputError
from graspapp.generators import make_generator
from graspapp.generators.base import REGISTRY as GENERATORS
from graspapp.geometry.gripper import centred_between_fingers, change_gripper
from graspapp.geometry.se3 import look_at, rot_z
from graspapp.motion.collision import CollisionWorld, Mode
from graspapp.motion.kinematics import Kinematics
from graspapp.motion.pick_planner import PickPlanner, PlannerConfig, PlanOutcome
from graspapp.perception import (PerceptionConfig, PerceptionResult, mirrored_far_side, observation_to_cloud,
                                 support_columns)
from graspapp.ranking import FilterReport, filter_grasps, level_first, make_ranker
from graspapp.ranking.rankers import REGISTRY as RANKERS, default_threshold
from graspapp.registry import Registry
from graspapp.robots import load_gripper, load_robot
from graspapp.types import GraspSet, Observation, PointCloud, StageResult


@dataclass(frozen=True)
class GeneratorConfig:
    name: str = "graspldm"
    num_grasps: int = 100
    # per backend: {"graspldm": {"sampler": "ddim"}, "file": {"path": "g.npz"}}; the chosen
    # backend takes its own table over its defaults (`graspapp list generators`)
    options: dict = field(default_factory=dict)
    # when none of a batch's grasps passes ranking and planning, ask again (the next seed),
    # up to this many batches of num_grasps in all (a pick; `graspapp grasp` takes one batch)
    batches: int = 8
    # when the planned grasp lies outside the first level group (ranking.level_first), a pick
    # draws up to this many more batches (within `batches`) for a more level one
    level_batches: int = 2
    # when those batches give no plan either, a pick takes one batch of this backend (its
    # options from the same table); the trial record names the backend of the executed grasp.
    # "" (or the generator itself): none. `--generator` on the command line clears it.
    fallback: str = "antipodal"

    def __post_init__(self):
        if not 1 <= self.num_grasps <= 10_000:
            raise ConfigError(f"generator.num_grasps must be 1-10000, got {self.num_grasps}")
        if not 1 <= self.batches <= 100:
            raise ConfigError(f"generator.batches must be 1-100, got {self.batches}")
        if not 0 <= self.level_batches <= 100:
            raise ConfigError(f"generator.level_batches must be 0-100, got {self.level_batches}")

    @property
    def fallback_backend(self) -> str | None:
        """The fallback backend, or None when there is none ("" or the generator itself)."""
        return None if self.fallback in ("", self.name) else self.fallback


@dataclass(frozen=True)
class RankingConfig:
    name: str = "analytic"  # no trained model; picks like the shipped classifier in the cell (docs/benchmarks.md)
    threshold: float | None = None  # None: the ranker's own (classifier 0.5, analytic 0.3)
    min_height: float = 0.005    # m above the table for the grasp centre
    max_approach_up: float = 0.2
    # grasps are tried in groups by their closing axis's |z component| (world frame): within
    # the first of these first, then the next, then the rest, each group by score
    # (ranking.filters.level_first: a tilted one jams the object against the support);
    # []: score order alone; None: the robot's own (robots/<robot>.toml, level_first)
    level_first: tuple[float, ...] | None = None
    # with the robot's frame known: fill the space under the observed object down to the
    # support (perception.cloud.support_columns) for the gripper-volume checks and planning
    fill_hidden: bool = True
    # after scoring, move each grasp that holds a thin part (2 cm or less across: a mug's wall
    # or handle) along its closing axis to centre the part (the seen points and their
    # mirrored far side), where the open gripper stays clear
    # (geometry.gripper.centred_between_fingers)
    centre: bool = True
    options: dict = field(default_factory=dict)  # per ranker, like generator.options

    def __post_init__(self):
        if self.threshold is not None and not 0.0 <= self.threshold <= 1.0:
            raise ConfigError(f"ranking.threshold must be in [0, 1] (scores are), got {self.threshold}")
        if not -1.0 <= self.max_approach_up <= 1.0:
            raise ConfigError(f"ranking.max_approach_up is a z component in [-1, 1], got {self.max_approach_up}")
        lf = self.level_first
        if lf is not None and not (all(0.0 <= t <= 1.0 for t in lf) and all(a < b for a, b in zip(lf, lf[1:]))):
            raise ConfigError("ranking.level_first is a list of ascending |z components| in [0, 1], "
                              f"got {list(lf)}")


@dataclass(frozen=True)
class SimConfig:
    depth_noise: bool = True
    gui: bool = False


@dataclass(frozen=True)
class PipelineConfig:
    robot: str = "fr3"
    generator: GeneratorConfig = GeneratorConfig()
    ranking: RankingConfig = RankingConfig()
    perception: PerceptionConfig = PerceptionConfig()
    planner: PlannerConfig = PlannerConfig()
    sim: SimConfig = SimConfig()


def with_robot_defaults(cfg: PipelineConfig) -> PipelineConfig:
    """``cfg`` with the settings it leaves to the robot (None) filled from its robot file."""
    if cfg.ranking.level_first is not None:
        return cfg
    return replace(cfg, ranking=replace(cfg.ranking, level_first=load_robot(cfg.robot).level_first))


def backend_options(registry: Registry, table: dict, chosen: str, where: str) -> dict:
    """The options of backend ``chosen`` from a per-backend ``table``; every table is
    checked (a misspelt backend or option is an error even when another one is chosen)."""
    for name, opts in table.items():
        if name not in registry.names() or not isinstance(opts, dict):
            raise ConfigError(f"{where} is one table per {registry.kind}, e.g. {where}.{chosen}.KEY=VALUE; "
                              f"'{name}' is not a {registry.kind} (valid: {', '.join(registry.names())})")
        registry.check_options(name, opts)
    return table.get(chosen, {})


def with_hidden(points: np.ndarray, hidden: np.ndarray | None) -> np.ndarray:
    """(N + M, 3): the observed points, then the hidden ones (none: the observed)."""
    return points if hidden is None else np.r_[points, hidden]


@dataclass(frozen=True)
class Proposal:
    """Everything between the observation and planning, with per-stage results."""

    perception: PerceptionResult | None
    generated: GraspSet | None      # camera frame, as the generator returned them
    ranked: GraspSet | None         # world frame, robot's gripper, filtered and sorted
    filters: FilterReport | None
    stages: list[StageResult]
    hidden: np.ndarray | None = None  # (M, 3) world: where the object is assumed though unseen (support_columns)

    @property
    def object_points(self) -> np.ndarray:
        """(N, 3) world: the observed cloud, then the ``hidden`` points."""
        return with_hidden(self.perception.cloud_world.points, self.hidden)

    @property
    def failed(self) -> str | None:
        return next((s.status for s in self.stages if not s.ok), None)


def rank_grasps(ranker, threshold: float, rc: RankingConfig, seen: PointCloud, grasps: GraspSet,
                gripper, hidden: np.ndarray | None = None, limits: dict | None = None) -> tuple[GraspSet, FilterReport]:
    """The rank stage: score ``grasps`` on the ``seen`` cloud (same frame), centre them on
    thin parts (``rc.centre``), drop those below ``threshold`` or whose open gripper meets
    the seen or ``hidden`` points, and order them. ``limits``: ``filter_grasps``'s reach,
    height, approach and support rules, in the robot's frame (then level closing axes
    first); None: none of those (a cloud in a camera or object frame), score order."""
    scored = ranker.score(seen, grasps, hidden=hidden)
    if rc.centre and seen.viewpoint is not None:   # after scoring: the ranker chooses among the grasps as given
        scored = replace(scored, poses=centred_between_fingers(
            scored.poses, np.r_[seen.points, mirrored_far_side(seen.points, seen.viewpoint)], gripper)[0])
    checked = PointCloud(with_hidden(seen.points, hidden), seen.frame)
    kept, report = filter_grasps(scored, checked, gripper, threshold=threshold,
                                 **(limits or dict(max_reach=np.inf, min_height=-np.inf, max_approach_up=np.inf)))
    return (level_first(kept, rc.level_first) if limits else kept.sorted()), report


class Pipeline:
    def __init__(self, cfg: PipelineConfig = PipelineConfig()):
        self.cfg = cfg = with_robot_defaults(cfg)
        self.robot = load_robot(cfg.robot)
        self.gripper = self.robot.gripper
        self.kin = Kinematics(self.robot)
        self.world = CollisionWorld(self.kin, support_margin=cfg.planner.support_margin)
        self.generator = make_generator(cfg.generator.name, gripper=self.gripper,
                                        **backend_options(GENERATORS, cfg.generator.options, cfg.generator.name,
                                                          "generator.options"))
        fb = cfg.generator.fallback_backend
        self.fallback = None if fb is None else make_generator(
            fb, gripper=self.gripper, **backend_options(GENERATORS, cfg.generator.options, fb, "generator.options"))
        self.ranker = make_ranker(cfg.ranking.name, gripper=self.gripper,
                                  **backend_options(RANKERS, cfg.ranking.options, cfg.ranking.name, "ranking.options"))
        self.threshold = (cfg.ranking.threshold if cfg.ranking.threshold is not None
                          else default_threshold(cfg.ranking.name))
        self.planner = PickPlanner(self.kin, self.world, cfg.planner)

    def warm_up(self) -> float:
        """Run a learned generator and the ranker once on a synthetic 6 cm box 0.5 m in front
        of the camera, so a cell's first capture does not wait for the model's first call;
        returns the seconds it took (0 for generators with nothing to warm)."""
        if not self.generator.slow_first_call:
            return 0.0
        t = time.perf_counter()
        u = np.random.default_rng(0).uniform(-0.03, 0.03, (512, 3))
        face = np.argmax(np.abs(u), axis=1)
        u[np.arange(len(u)), face] = np.sign(u[np.arange(len(u)), face]) * 0.03   # onto the box's faces
        normals = np.zeros_like(u)
        normals[np.arange(len(u)), face] = np.sign(u[np.arange(len(u)), face])
        cloud = PointCloud(u + [0.0, 0.0, 0.5], "camera", normals)
        grasps = self.generator.generate(cloud, 10, seed=0)
        if len(grasps):  # the camera as the world frame
            self.ranker.score(PointCloud(cloud.points, "world", normals), self.to_world(grasps, np.eye(4)))
        return time.perf_counter() - t

    def add_workcell_boxes(self, boxes) -> None:
        for b in boxes:
            self.world.add_box(b.name, b.T_world_box, b.size, support=b.name == "support")

    # -- perception, generation, ranking ------------------------------------------------
    def propose(self, obs: Observation, *, seed: int, robot_frame: bool = True,
                num_grasps: int | None = None, fallback: bool = False) -> Proposal:
        """Perception, generation, ranking. ``robot_frame`` False: the observation's world
        frame is not the robot base (no camera pose known), so reach, table height and
        the approach-from-below filters are skipped. ``num_grasps``: instead of the config's.
        ``fallback``: the fallback generator's grasps instead (``generator.fallback``)."""
        if fallback and self.fallback is None:
            raise ConfigError("no fallback generator is configured (generator.fallback)")
        stages: list[StageResult] = []
        t = time.perf_counter()
        try:
            perc = observation_to_cloud(obs, self.cfg.perception)
        except InputError as e:
            stages.append(StageResult("perceive", "object not visible", time.perf_counter() - t, {"error": str(e)}))
            return Proposal(None, None, None, None, stages)
        stages.append(StageResult("perceive", "ok", time.perf_counter() - t, {"points": len(perc.cloud_cam)}))

        t = time.perf_counter()
        generator = self.fallback if fallback else self.generator
        generated = generator.generate(perc.cloud_cam, num_grasps or self.cfg.generator.num_grasps, seed=seed,
                                       observation=obs)
        detail = {"grasps": len(generated), **({"backend": self.cfg.generator.fallback} if fallback else {})}
        stages.append(StageResult("generate", "ok" if len(generated) else "no grasps", time.perf_counter() - t,
                                  detail))
        if not len(generated):
            return Proposal(perc, generated, None, None, stages)

        t = time.perf_counter()
        world = self.to_world(generated, perc.T_world_cam)
        rc, wc = self.cfg.ranking, self.robot.workcell
        seen = perc.cloud_world
        hidden = support_columns(seen.points, wc.support_top) if robot_frame and rc.fill_hidden else None
        limits = (dict(max_reach=self.robot.max_reach, min_height=rc.min_height, max_approach_up=rc.max_approach_up,
                       support=wc.support_bounds, backoff=self.cfg.planner.max_backoff) if robot_frame else None)
        ranked, report = rank_grasps(self.ranker, self.threshold, rc, seen, world, self.gripper, hidden, limits)
        status = "ok" if len(ranked) else ("none above threshold" if report.below_threshold else "no grasps")
        stages.append(StageResult("rank", status, time.perf_counter() - t,
                                  {"kept": len(ranked), **asdict(report)}))
        return Proposal(perc, generated, ranked, report, stages, hidden)

    def to_world(self, grasps: GraspSet, T_world_cam: np.ndarray) -> GraspSet:
        """Generator output (camera or world frame, any registered gripper) -> world frame,
        this robot's gripper."""
        if grasps.frame == "camera":
            grasps = grasps.transformed(T_world_cam, "world")
        elif grasps.frame != "world":
            raise InputError(f"generator returned grasps in frame '{grasps.frame}'; expected 'camera' or 'world'")
        if grasps.gripper != self.gripper.name:
            src = load_gripper(grasps.gripper)
            grasps = GraspSet(change_gripper(grasps.poses, src, self.gripper), grasps.widths, grasps.scores,
                              grasps.frame, self.gripper.name)
        return grasps

    # -- planning -------------------------------------------------------------------------
    def plan(self, q_now: np.ndarray, proposal: Proposal, place_position: np.ndarray, support_z: float,
             *, seed: int) -> PlanOutcome:
        return self.planner.plan(q_now, proposal.ranked, proposal.object_points, place_position, support_z, seed=seed)

    def observation_configuration(self, target: np.ndarray, q_seed: np.ndarray, rng) -> np.ndarray | None:
        """Joint configuration whose camera looks at ``target`` (world) from the robot file's
        distance and elevation, collision-free; tries rolls about the boresight and small
        azimuth changes."""
        spec = self.robot.observation
        el = np.radians(spec.elevation_deg)
        base_dir = -target[:2] / max(np.linalg.norm(target[:2]), 1e-6)
        for daz in (0.0, 15.0, -15.0, 30.0, -30.0):
            az = np.radians(spec.azimuth_deg - 180.0 + daz)
            u = rot_z(az)[:2, :2] @ base_dir
            eye = target + spec.distance * np.r_[np.cos(el) * u, np.sin(el)]
            T_look = look_at(eye, target)
            for roll in (0.0, np.pi / 2, -np.pi / 2, np.pi):
                T = T_look.copy()
                T[:3, :3] = T_look[:3, :3] @ rot_z(roll)
                q = self.kin.ik(T, self.robot.camera_frame, q_seed, rng=rng, restarts=6,
                                accept=lambda q: self.world.is_valid(q, Mode.TRANSIT))
                if q is not None:
                    return q
        return None
