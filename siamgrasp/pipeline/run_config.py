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
from siamgrasp.pipeline.presample import PresampleConfig, presample_plan
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.pipeline.train_ssd import Method, TrainSSDConfig, check_method, uses_score
from siamgrasp.preset_names import PRESET_NAMES
from siamgrasp.sim import WorldConfig

Schedule = Literal["pipelined", "sequential"]
SCHEDULES = get_args(Schedule)
# Who gives the proposed method its S: "sn", the Siamese networks (the method), or, as
# diagnostics (pipeline/oracle_score.py), "oracle", the simulator's true error, and
# "oracle-position", its position term alone (what a camera blind to the skew could give).
Teacher = Literal["sn", "oracle", "oracle-position"]
TEACHERS = get_args(Teacher)


@dataclass(frozen=True)
class RunConfig:
    """Algorithm 1 end to end: the run's own settings, the cell and the networks the stages
    share, and each stage's own config (every field an option: `--collect.n_obj 3`)."""

    method: Method = "proposed"  # "proposed" (S and alpha_k, Eq. 1-2) or "baseline" (S = alpha = 1)
    teacher: Teacher = "sn"  # S of the proposed method: "sn" (Eq. 6) or an oracle (diagnostic)
    n_env: int = 50  # N_env: scenes of the online loop
    eval_every: int = 1  # evaluate the SSD after every this many scenes (Section IV-D)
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
    presample: PresampleConfig = field(default_factory=PresampleConfig)  # |d'| and its draws
    collect: CollectConfig = field(default_factory=CollectConfig)  # N_obj, N_trial per scene
    # SSD iterations after each scene: 10000 iterations over N_env = 50 scenes (Section V-A).
    train_ssd: TrainSSDConfig = field(default_factory=TrainSSDConfig)
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)  # Section IV-D's protocol

    def __post_init__(self) -> None:
        owner = "RunConfig"
        one_of(owner, "schedule", self.schedule, SCHEDULES)
        one_of(owner, "device", self.device, DEVICES)
        one_of(owner, "teacher", self.teacher, TEACHERS)
        require(
            self.teacher == "sn" or not self.baseline,
            f"{owner}.teacher {self.teacher} gives S to the proposed method; the baseline has "
            "S = 1",
        )
        for name in ("n_env", "eval_every", "eval_workers"):
            positive(owner, name, getattr(self, name))
        check_method(owner, self.method, self.ssd)
        self.world.require_room(owner, "collect.n_obj", self.collect.n_obj)
        self.world.require_room(owner, "evaluate.max_objects", self.evaluate.max_objects)
        presample_plan(self.presample, self.world.n_design_groups)  # enough for every design

    @property
    def baseline(self) -> bool:
        """Whether the SSD is taught without S (the baseline, or the alpha_only ablation):
        then no SN is trained and every success has S = 1."""
        return not uses_score(self.method)


PAPER = RunConfig()  # Algorithm 1's parameters: 30 pre-samples, N_env 50, N_trial 5, N_obj 5
# The same loop sized to finish in a few minutes on a 2-core laptop, every artefact included.
QUICK = RunConfig(
    n_env=4,
    eval_every=2,
    sn=SiameseConfig(pretrain_steps=100, train_steps=30),
    collect=CollectConfig(n_obj=3, max_attempts=15),
    train_ssd=TrainSSDConfig(iterations=40),
    evaluate=EvaluateConfig(trials_per_setup=4),
)
# The smallest loop on which the method's effect is measurable, ~10 minutes a run
# on one core: 20 scenes of 5 cylinders (100 picks), 2,000 SSD iterations (100 a scene),
# 100 SN updates a scene, the paper's 100-trial evaluation after every 5 scenes.
MEDIUM = RunConfig(
    n_env=20,
    eval_every=5,
    sn=SiameseConfig(train_steps=100),
    train_ssd=TrainSSDConfig(iterations=100),
)
# The smallest loop that still runs every stage: for smoke tests and CI.
TINY = RunConfig(
    n_env=3,
    eval_every=1,
    schedule="sequential",
    sn=SiameseConfig(input_size=32, pretrain_steps=5, train_steps=3, batch_pairs=8),
    ssd=SSDConfig.of(batch_size=4),
    presample=PresampleConfig(n_presamples=6),
    collect=CollectConfig(n_obj=2, max_attempts=5),
    train_ssd=TrainSSDConfig(iterations=3),
    evaluate=EvaluateConfig(trials_per_setup=1),
)
# Named in preset_names.py, in its order (the command line reads the names without MuJoCo).
PRESETS = dict(zip(PRESET_NAMES, (PAPER, MEDIUM, QUICK, TINY), strict=True))


def preset(name: str, **overrides: object) -> RunConfig:
    one_of("run", "preset", name, PRESETS)
    return dataclasses.replace(PRESETS[name], **overrides)
