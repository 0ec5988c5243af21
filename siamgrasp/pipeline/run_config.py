"""Settings of the online loop (Algorithm 1) and its two presets."""

import dataclasses
from dataclasses import dataclass, field
from typing import Literal, get_args

from siamgrasp.config_checks import one_of, positive, require
from siamgrasp.models.device import DEVICES, Device
from siamgrasp.models.grasp_score import ScoreConfig
from siamgrasp.models.siamese import SiameseConfig
from siamgrasp.models.ssd import SSDConfig
from siamgrasp.pipeline.collect import CollectConfig
from siamgrasp.pipeline.evaluate import EvaluateConfig
from siamgrasp.pipeline.presample import PresampleConfig
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.pipeline.train_ssd import METHODS, Method, TrainSSDConfig
from siamgrasp.sim import WorldConfig

Schedule = Literal["pipelined", "sequential"]
SCHEDULES = get_args(Schedule)


@dataclass(frozen=True)
class RunConfig:
    """Algorithm 1 end to end. Parameter names follow the paper; each default is the stage
    config's own (the stage configs below are derived from these fields)."""

    method: Method = TrainSSDConfig.method  # "proposed" (S and alpha_k, Eq. 1-2) or "baseline"
    n_presamples: int = PresampleConfig.n_presamples  # |d'| (Algorithm 1 parameters)
    n_env: int = 50  # N_env: scenes of the online loop
    n_obj: int = CollectConfig.n_obj  # N_obj: objects per scene
    n_trial: int = CollectConfig.n_trial  # N_trial: predicted candidates tried before random poses
    max_attempts: int = (
        CollectConfig.max_attempts
    )  # grasp attempts per scene, so that a scene always ends
    # SSD iterations after each scene: 10000 iterations over N_env = 50 scenes (Section V-A).
    ssd_iterations_per_scene: int = TrainSSDConfig.iterations
    eval_every: int = 1  # evaluate the SSD after every this many scenes (Section IV-D)
    eval_trials_per_setup: int = (
        EvaluateConfig.trials_per_setup
    )  # Section IV-D: 20 trials for each of 1..5 objects
    # "pipelined": scene n is collected with the SSD trained on scenes < n-1 while another
    # process trains on scene n-1 (parallel and deterministic); "sequential": the same
    # dependencies, computed in one process (for debugging); both give identical versions.
    schedule: Schedule = "pipelined"
    # Where the SNs and the SSD train and run: "auto" (cuda when torch sees one), "cpu" or
    # "cuda". The CPU is the reference: hashes differ between devices (models/device.py).
    device: Device = "auto"
    eval_workers: int = 1  # processes sharing each evaluation's trials (identical results)
    world: WorldConfig = field(default_factory=WorldConfig)  # the robot cell and its optimum
    policy: RandomPolicyConfig = field(default_factory=RandomPolicyConfig)  # d_rand of Alg. 1
    sn: SiameseConfig = field(default_factory=SiameseConfig)  # Siamese networks (Table I)
    score: ScoreConfig = field(default_factory=ScoreConfig)  # S from SN distances (Eq. 6)
    ssd: SSDConfig = field(default_factory=SSDConfig)  # the grasp detector (Table I)

    def __post_init__(self) -> None:
        owner = "RunConfig"
        one_of(owner, "method", self.method, METHODS)
        one_of(owner, "schedule", self.schedule, SCHEDULES)
        one_of(owner, "device", self.device, DEVICES)
        for name in (
            "n_presamples",
            "n_env",
            "n_obj",
            "n_trial",
            "max_attempts",
            "ssd_iterations_per_scene",
            "eval_every",
            "eval_trials_per_setup",
            "eval_workers",
        ):
            positive(owner, name, getattr(self, name))
        require(
            self.ssd.loss.potential_alpha and self.ssd.loss.use_score_weight,
            "ssd.loss.potential_alpha and ssd.loss.use_score_weight follow the method: set "
            "method instead",
        )
        require(
            self.n_obj <= self.world.max_objects,
            f"{owner}.n_obj must be <= {self.world.max_objects}, got {self.n_obj}",
        )

    @property
    def baseline(self) -> bool:
        return self.method == "baseline"

    # The stage configs of one run, derived here and nowhere else.
    def presample_config(self) -> PresampleConfig:
        return PresampleConfig(n_presamples=self.n_presamples, world=self.world)

    def collect_config(self) -> CollectConfig:
        return CollectConfig(
            n_obj=self.n_obj,
            n_trial=self.n_trial,
            max_attempts=self.max_attempts,
            world=self.world,
            policy=self.policy,
        )

    def train_ssd_config(self) -> TrainSSDConfig:
        """One scene's SSD training; the method decides Eq. 1-2's feedback."""
        return TrainSSDConfig(
            iterations=self.ssd_iterations_per_scene, method=self.method, ssd=self.ssd
        )

    def evaluate_config(self) -> EvaluateConfig:
        return EvaluateConfig(
            trials_per_setup=self.eval_trials_per_setup,
            max_objects=self.world.max_objects,
            world=self.world,
            policy=self.policy,
        )


PAPER = RunConfig()  # Algorithm 1's parameters: 30 pre-samples, N_env 50, N_trial 5, N_obj 5
# The same loop sized to finish in a few minutes on a 2-core laptop, every artefact included.
QUICK = RunConfig(
    n_env=4,
    n_obj=3,
    max_attempts=15,
    ssd_iterations_per_scene=40,
    eval_every=2,
    eval_trials_per_setup=4,
    sn=SiameseConfig(pretrain_steps=100, train_steps=30),
)
# The smallest loop on which the method's effect is measurable (issue 10), ~10 minutes a run
# on one core: 20 scenes of 5 cylinders (100 picks), 2,000 SSD iterations (100 a scene),
# 100 SN updates a scene, the paper's 100-trial evaluation after every 5 scenes.
MEDIUM = RunConfig(
    n_env=20,
    ssd_iterations_per_scene=100,
    eval_every=5,
    sn=SiameseConfig(train_steps=100),
)
# The smallest loop that still runs every stage: for smoke tests and CI.
TINY = RunConfig(
    n_presamples=6,
    n_env=3,
    n_obj=2,
    max_attempts=5,
    ssd_iterations_per_scene=3,
    eval_every=1,
    eval_trials_per_setup=1,
    schedule="sequential",
    sn=SiameseConfig(input_size=32, pretrain_steps=5, train_steps=3, batch_pairs=8),
    ssd=SSDConfig.of(batch_size=4),
)
PRESETS = {"paper": PAPER, "medium": MEDIUM, "quick": QUICK, "tiny": TINY}


def preset(name: str, **overrides: object) -> RunConfig:
    one_of("run", "preset", name, PRESETS)
    return dataclasses.replace(PRESETS[name], **overrides)
