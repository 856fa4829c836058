"""What a training run is: the configurations of ``lanro-train --online`` and ``--offline``
(:class:`OnlineConfig`, :class:`OfflineConfig`, recorded in a run's ``config.json``) and the named
presets of the online loop, in one place. The command, the trainers, the experiment harness and the
tests all take their settings from here.

The presets (docs/training.md):

- the default: the sample-efficient loop the ablations found (25 cycles, 16 episodes per worker per
  cycle, 120 updates per cycle: 4x the paper's updates per env step), at a quarter of the paper's env
  steps per mode (10 / 15 / 15 / 25 epochs of 40,000 env steps on 2 workers for Default / Color /
  Shape / ColorShape);
- ``paper``: the paper's loop (16 workers, 50 cycles, 2 episodes per worker, 30 updates per cycle), its
  epochs per mode (20 / 30 / 30 / 50), one critic, no target clipping, SAC's usual target entropy.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from lanro.agent.lcsac import SacConfig, check_bc_on
from lanro.datasets.provenance import Environment
from lanro.env.modes import Mode
from lanro.env.registration import paper_env_id
from lanro.hindsight.relabelling import PAPER_K, PAPER_STRATEGY, RelabelConfig, Strategy
from lanro.hipss.metrics import MEANING_GATE
from lanro.runtime.cluster import check_backend
from lanro.runtime.run_dir import INPUT_FINGERPRINTS
from lanro.settings import SettingError
from lanro.train.replay import HindsightSampling

# the online loops, by preset name (None: the default)
DEFAULT_LOOP = {"cycles": 25, "episodes_per_worker": 16, "updates_per_cycle": 120}
PAPER_LOOP = {"cycles": 50, "episodes_per_worker": 2, "updates_per_cycle": 30}
LOOPS = {None: DEFAULT_LOOP, "paper": PAPER_LOOP}
# epochs per mode: a quarter of the paper's env steps by default, the paper's with the preset
QUARTER_EPOCHS = {"default": 10, "color": 15, "shape": 15, "colorshape": 25}
PAPER_EPOCHS = {"default": 20, "color": 30, "shape": 30, "colorshape": 50}
EPOCHS = {None: QUARTER_EPOCHS, "paper": PAPER_EPOCHS}
DEFAULT_WORKERS = 2  # this machine's cores
WORKERS = {None: DEFAULT_WORKERS, "paper": 16}  # the paper ran 16 MPI workers
PRESETS = ("paper",)
ONLINE_RELABEL_RATIO = 0.25  # the authors' share of every batch drawn from relabelled transitions


def preset_loop(preset: str | None, mode: str) -> dict:
    """The loop settings of a preset (``None``: the default) for ``mode``: workers, epochs, cycles,
    episodes per worker and updates per cycle."""
    if preset not in LOOPS:
        raise ValueError(f"unknown preset {preset!r}: choose one of {', '.join(PRESETS)} or none")
    return {
        "workers": WORKERS[preset],
        "epochs": EPOCHS[preset][Mode.parse(mode).value],
        **LOOPS[preset],
    }


HINDSIGHT_MODES = ("none", "heir", "hipss", "heir+hipss")


# online, the temperature steers towards entropy 0 rather than SAC's usual -|A|: measured to keep the
# harder modes exploring (docs/results.md, the target entropy); offline and the paper's preset keep -|A|
ONLINE_TARGET_ENTROPY = 0.0


@dataclass(frozen=True)
class OnlineConfig:
    """What ``lanro-train --online`` runs (defaults: what learns well on a 2-core machine)."""

    mode: str = "default"
    num_objects: int = 2
    hindsight: str = "none"
    hindsight_prob: float = 0.25  # the paper's share of episodes that can give the expert signal
    workers: int = DEFAULT_WORKERS
    epochs: int = QUARTER_EPOCHS["default"]  # 400,000 env steps: a quarter of the paper's Default budget
    cycles: int = DEFAULT_LOOP["cycles"]
    episodes_per_worker: int = DEFAULT_LOOP["episodes_per_worker"]
    updates_per_cycle: int = DEFAULT_LOOP["updates_per_cycle"]
    eval_episodes: int = 20
    replay_size: int = 1_000_000
    strategy: str = PAPER_STRATEGY.value  # online the paper's; lanro-relabel's default is final, k 50
    k: int = PAPER_K
    relabel_ratio: float = ONLINE_RELABEL_RATIO
    relabel_share: str = "fixed"  # always relabel_ratio of a batch (the authors'), or "capped"
    relabel_reward: str = "signal"  # or "held": also reward the steps where the relabelled goal holds
    n_step: int = 1  # m-step returns of up to this many steps (1: one-step SAC, the paper's)
    hipss_gate: float = MEANING_GATE
    # which transitions the behaviour cloning of --bc-weight imitates: "all", or "achieving" (those of
    # episodes that achieve their instruction and every relabelled one: self-imitation)
    bc_on: str = "all"
    prefill: tuple[str, ...] = ()
    record: str | None = None
    seed: int = 0
    threads: int = 1  # env workers share the cores: more learner threads spin-wait and collapse
    backend: str = "local"  # rollout workers as local processes or as Ray actors
    address: str | None = None  # with backend "ray": the cluster (None: a private local instance)
    sac: SacConfig = field(default_factory=lambda: SacConfig(target_entropy=ONLINE_TARGET_ENTROPY))

    def __post_init__(self) -> None:
        if self.hindsight not in HINDSIGHT_MODES:
            raise SettingError("hindsight", f"{self.hindsight!r}: choose one of {', '.join(HINDSIGHT_MODES)}")
        Mode.parse(self.mode)
        Strategy.parse(self.strategy)
        for name in (
            "epochs",
            "cycles",
            "episodes_per_worker",
            "eval_episodes",
            "replay_size",
            "threads",
            "n_step",
        ):
            if getattr(self, name) < 1:
                raise SettingError(name, f"{getattr(self, name)}: must be at least 1")
        self.sampling()  # refuses an unknown share or reward rule
        check_bc_on(self.bc_on)
        if self.workers < 0:
            raise SettingError("workers", f"{self.workers}: must be 0 (roll out in the learner) or more")
        check_backend(self.backend)
        if self.backend == "ray" and self.workers < 1:
            raise SettingError("workers", "the ray backend needs 1 or more (the Ray actors)")

    def sampling(self) -> HindsightSampling:
        """How relabelled transitions enter this run's batches."""
        return HindsightSampling(
            RelabelConfig(self.strategy, self.k, reward_rule=self.relabel_reward),
            self.relabel_ratio,
            share=self.relabel_share,
        )

    @property
    def uses_expert(self) -> bool:
        """Whether the expert signal feeds relabelling."""
        return self.hindsight in ("heir", "heir+hipss")

    @property
    def uses_hipss(self) -> bool:
        """Whether HIPSS is trained alongside."""
        return self.hindsight in ("hipss", "heir+hipss")

    def env_kwargs(self) -> dict:
        """Keyword arguments of the training environment. A HIPSS run without HEIR records every expert
        signal, only to measure HIPSS's labels against the expert's words; relabelling never reads it."""
        recorded = self.hindsight_prob if self.uses_expert else (1.0 if self.uses_hipss else 0.0)
        return {
            "mode": Mode.parse(self.mode).value,
            "num_objects": self.num_objects,
            "hindsight_prob": recorded,
        }

    def environment(self) -> Environment:
        """The environment the run's episodes are recorded in (for ``--record`` and ``--prefill``)."""
        env_id = paper_env_id(Mode.parse(self.mode), hindsight=self.env_kwargs()["hindsight_prob"] > 0)
        return Environment.build(env_id, self.env_kwargs(), self.mode, self.num_objects)

    def as_dict(self) -> dict:
        """JSON-ready, for the run's config.json."""
        return {"trainer": "online", **asdict(self), "prefill": list(self.prefill)}

    @classmethod
    def from_dict(cls, payload: dict) -> OnlineConfig:
        """Inverse of :meth:`as_dict`."""
        fields = {
            k: v for k, v in payload.items() if k not in ("trainer", "sac", "prefill", INPUT_FINGERPRINTS)
        }
        return cls(
            prefill=tuple(payload.get("prefill", ())), sac=SacConfig.from_dict(payload["sac"]), **fields
        )


# behaviour cloning's weight offline: of the order of |Q| (about 40 here), so that imitating the achieving
# transitions grounds the words (docs/training.md#behaviour-cloning-offline)
OFFLINE_BC_WEIGHT = 100.0
OFFLINE_BC_ON = "achieving"  # offline, only transitions that achieve their instruction are imitated
BC_ON_BEFORE_ITS_OPTION = "all"  # what runs recorded before bc_on was a setting imitated


@dataclass(frozen=True)
class OfflineConfig:
    """What ``lanro-train --offline`` runs."""

    datasets: tuple[str, ...]
    # offline learning on a 1,000-episode dataset peaks within a few thousand updates and then falls
    # (docs/results.md#offline-defaults); a larger dataset can take more with --steps
    steps: int = 5_000
    eval_every: int = 1_000
    eval_episodes: int = 20
    seed: int = 0
    threads: int = 1  # a second thread collapses when another core is busy (docs/benchmarks.md)
    relabel_ratio: float | None = None  # share of relabelled transitions per batch (None: uniform)
    mode: str | None = None  # the datasets' mode, recorded for labels (lanro-eval --compare)
    # which transitions behaviour cloning imitates: "all", or "achieving" (those of episodes that achieve
    # their instruction: the successful episodes and every relabelled transition)
    bc_on: str = OFFLINE_BC_ON
    sac: SacConfig = field(default_factory=lambda: SacConfig(bc_weight=OFFLINE_BC_WEIGHT))

    def __post_init__(self) -> None:
        check_bc_on(self.bc_on)

    def as_dict(self) -> dict:
        """JSON-ready, for the run's config.json."""
        return {"trainer": "offline", **asdict(self), "datasets": list(self.datasets)}

    @classmethod
    def from_dict(cls, payload: dict) -> OfflineConfig:
        """Inverse of :meth:`as_dict`; a run recorded before ``bc_on`` was a setting cloned every
        transition, and is read so, whatever today's default."""
        fields = {
            k: v for k, v in payload.items() if k not in ("trainer", "sac", "datasets", INPUT_FINGERPRINTS)
        }
        fields.setdefault("bc_on", BC_ON_BEFORE_ITS_OPTION)
        return cls(datasets=tuple(payload["datasets"]), sac=SacConfig.from_dict(payload["sac"]), **fields)
