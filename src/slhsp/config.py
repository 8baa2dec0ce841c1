"""Typed, documented configuration: defaults, YAML presets and ``key=value`` overrides.

A configuration is built as ``defaults <- preset (YAML) <- overrides``. Presets live in
``slhsp/configs/*.yaml`` (``paper``, ``cpu``, ``babyai``, ``tiny``); a path to any YAML file
works too. Overrides use dotted keys and YAML values (``skills.beta=0.02``,
``data.ann_percent=5``). Every run writes its resolved configuration to ``config.yaml``.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any, Literal, get_origin

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from slhsp.registry import env_names, method_names


def _registered(value: str, kind: str, names: tuple[str, ...]) -> str:
    """``value`` if it is one of the registered ``names``, else a ValueError listing them."""
    if value not in names:
        raise ValueError(f"unknown {kind} {value!r}; {kind}s: {', '.join(names)}")
    return value


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class DataConfig(_Section):
    """Where the episodes come from and how sparse the annotations are."""

    env: str = Field("babyai", description="environment of the episodes (babyai, alfred, ...)")
    train: str = Field("", description="episode store of the train split")
    valid: dict[str, str] = Field(
        default_factory=dict, description="validation splits by name -> episode store"
    )
    seg_percent: float = Field(
        10.0, ge=0, le=100, description="% of train trajectories that keep their segmentation"
    )
    ann_percent: float = Field(
        10.0, ge=0, le=100, description="% of train trajectories that keep their instructions"
    )
    split_seed: int | None = Field(None, description="seed of the sparse split (None: run seed)")
    # not in the paper ("" = the paper): the train trajectories again with the scene navigator's
    # paths in place of the expert's navigation (`slhsp data alfred --renavigate`); SLHSP's
    # segmentation, skill VAE and skill prior also learn from them, each annotated exactly when
    # its expert trajectory is (no annotation is added)
    renavigated: str = Field(
        "", description="store of the train trajectories renavigated (low level only)"
    )
    # how that store was made, so that an experiment can build it: the scene navigator's paths
    # (`slhsp data alfred --renavigate`) or arrivals knocked off their pose and the way back
    # (`--perturb-arrivals`)
    renavigation: Literal["scene", "perturbed"] = Field(
        "scene", description="how data.renavigated was made (what an experiment builds)"
    )
    # not in the paper (which templates navigation only, section 4.1): every annotated step's plan
    # text is a template read from the expert's actions in it (EnvSpec.step_templates)
    step_texts: Literal["annotations", "templates"] = Field(
        "annotations",
        description="plan texts of non-navigation steps: the annotations' words, or templates",
    )
    max_episodes: int | None = Field(None, ge=1, description="use only the first N train episodes")
    # the metrics each stage writes to metrics.json are computed on these episodes
    max_valid_episodes: int | None = Field(None, ge=1, description="first N per valid split")

    @field_validator("env")
    @classmethod
    def _known_env(cls, value: str) -> str:
        return _registered(value, "environment", env_names())


class ModelConfig(_Section):
    """Sizes shared by the transformer networks (paper 3.5)."""

    d_model: int = Field(128, ge=8, description="width of every embedding and transformer")
    n_layers: int = Field(2, ge=1, description="layers of every transformer")
    n_heads: int = Field(4, ge=1, description="attention heads")
    d_ff: int = Field(256, ge=8, description="feed-forward width inside transformer layers")
    dropout: float = Field(0.1, ge=0, lt=1, description="dropout in transformers")
    # dropout on the attention weights alone (null: `dropout`); 0 lets torch's fused attention
    # kernels run on a CPU (the attention op about 3x faster), a departure from the paper; on the
    # cpu pipeline it gained nothing and cost 6 points of v_exact (docs/results.md), so no preset
    # sets it
    attention_dropout: float | None = Field(
        None, ge=0, lt=1, description="dropout on attention weights (null: dropout)"
    )
    z_dim: int = Field(32, ge=1, description="dimension of the latent skill z")
    max_steps: int = Field(512, ge=8, description="longest trajectory the position table covers")
    max_text_tokens: int = Field(64, ge=4, description="longest goal/instruction in tokens")
    vocab_size: int = Field(2000, ge=32, description="size of the tokenizer trained on train text")


class StageConfig(_Section):
    """Optimisation of one training stage (AdamW, step decay as in paper 4.4)."""

    epochs: int = Field(5, ge=0, description="passes over the stage's data")
    batch_size: int = Field(16, ge=1, description="examples per optimisation step (global)")
    lr: float = Field(1e-4, gt=0, description="initial learning rate")
    lr_final: float = Field(1e-5, gt=0, description="learning rate after the decay epoch")
    decay_epoch: int = Field(10, ge=0, description="epoch after which lr_final is used")
    weight_decay: float = Field(0.01, ge=0, description="AdamW weight decay")
    grad_clip: float = Field(1.0, ge=0, description="max gradient norm (0: no clipping)")
    max_steps: int | None = Field(
        None,
        ge=1,
        description="step budget: fewer epochs (decay epoch scaled alike) when epochs x "
        "batches per epoch would exceed it (None: no budget)",
    )
    # not in the paper when set: this stage's training arithmetic, in place of trainer.precision
    precision: Literal["fp32", "bf16", "auto"] | None = Field(
        None, description="this stage's training arithmetic (None: trainer.precision)"
    )


class SeparatorConfig(StageConfig):
    """Separator pi_se and the segmentation of the unannotated set with it."""

    # null: the threshold with the best boundary F1 on held-out seg trajectories (the class
    # weighting shifts probabilities, the more so the rarer the boundaries)
    threshold: float | None = Field(None, gt=0, lt=1, description="end probability of a boundary")
    holdout_percent: float = Field(10.0, ge=0, lt=100, description="% of seg held out for it")
    # annotations of one trajectory share its steps and labels; only the goal text differs
    one_per_trajectory: bool = Field(False, description="one episode per trajectory")
    # not in the paper (False = the paper): a second head reads step t+1 to say whether step t
    # ended a subtask, and segments D offline; online the causal end head still decides
    hindsight: bool = Field(False, description="segment D with a head that reads the next step")


class SkillsConfig(StageConfig):
    """Skill VAE (Algorithm 1)."""

    beta: float = Field(0.01, ge=0, description="weight of the KL regulariser (Eq. 5)")
    # analytic: KL(q || N(0, I)) in closed form; sample: log q(z) - log p(z) at z ~ q (Eq. 5)
    kl_estimator: Literal["analytic", "sample"] = Field("analytic", description="KL form")
    # Eq. 5 writes q(z | s_m:n); the paper's text also feeds the goal to the encoder network
    encoder_goal: bool = Field(False, description="the skill encoder q also reads the goal")
    # annotations of one trajectory share its steps; q does not read the goal by default
    one_per_trajectory: bool = Field(True, description="learn from each trajectory once")
    # not in the paper (0 = the paper): an ablation that makes the decoder act without a skill
    skill_dropout: float = Field(
        0.0, ge=0, le=1, description="chance that a segment's z is replaced by 0 in training"
    )


class PriorConfig(StageConfig):
    """Skill prior p(z | g) (Algorithm 2)."""

    # not in the paper (False = the paper): p(z | g, o_m), the prior also reads the observation
    # at the subtask's start, so that a skill can depend on where the agent stands
    observation: bool = Field(
        False, description="the prior also reads the observation at the subtask's start"
    )
    observation_dropout: float = Field(
        0.0, ge=0, lt=1, description="observation prior: training examples that see no o_m"
    )
    # not in the paper (False = the paper): p(z | g_j, g_j+1), the prior also reads the planned
    # instruction after this one, so that a Go to can head for what the next step acts on
    following: bool = Field(
        False, description="the prior also reads the next planned instruction (none after the last)"
    )


class PolicyConfig(StageConfig):
    """The baselines' text-conditioned policy (sized by ``model``, like the skill decoder)."""

    # each trajectory is one example per epoch whose annotations are drawn in turn
    one_per_trajectory: bool = Field(True, description="learn from each trajectory once")


class DescriberConfig(StageConfig):
    """Describer pi_de: a T5 model (the paper's), or retrieval from the annotated plans."""

    # not in the paper: "retrieval" plans by the annotated plans of the nearest goals
    # (slhsp.models.retrieval_describer); nothing is optimised, the T5 fields are not read
    kind: Literal["t5", "retrieval"] = Field(
        "t5", description="t5 (the paper's seq2seq) or retrieval (nearest annotated plans)"
    )
    neighbours: int = Field(
        5, ge=1, description="retrieval: the nearest agreeing annotated plans that vote"
    )
    # not in the paper: a neighbour plan that, filled with the goal's objects, asks what the
    # environment's objects cannot do ("pick up the counter") takes no part in the vote
    # (Lexicon.plausible; ALFRED's affordances, slhsp.envs.alfred.plan_rules)
    affordances: bool = Field(
        False, description="retrieval: leave out plans the object affordances rule out"
    )
    pretrained: str | None = Field(
        None, description="local T5 checkpoint folder to fine-tune (None: train from scratch)"
    )
    d_model: int = Field(128, ge=8, description="T5 width when trained from scratch")
    n_layers: int = Field(2, ge=1, description="T5 encoder and decoder layers from scratch")
    n_heads: int = Field(4, ge=1, description="T5 attention heads from scratch")
    d_ff: int = Field(256, ge=8, description="T5 feed-forward width from scratch")
    dropout: float = Field(0.1, ge=0, lt=1, description="T5 dropout from scratch")
    # goal + previous instructions; the oldest instructions are dropped beyond it
    max_input_tokens: int = Field(192, ge=8, description="longest describer input in tokens")
    max_new_tokens: int = Field(32, ge=1, description="longest generated instruction")
    # not in the paper (False = the paper's pi_de(g_j | g_1:j-1, I), whole plan written ahead):
    # closed loop, one instruction after each subtask, reading how each instruction ended and
    # what the agent has observed (slhsp.envs.grounding)
    grounded: bool = Field(
        False, description="closed loop: also read the verdicts so far and what was observed"
    )
    # grounded only: the share of extra training examples in which the last instruction failed
    # and is written again (the expert never fails, so retries are taught this way)
    retry_fraction: float = Field(
        0.2, ge=0, le=1, description="grounded: extra examples that retry a failed instruction"
    )
    # not in the paper: the goal's objects become placeholders in its input and output, filled
    # back with the goal's words (slhsp.envs.lexicon; ALFRED and BabyAI)
    delexicalize: bool = Field(
        False, description="read and write the goal's objects as placeholders (ALFRED, BabyAI)"
    )

    # not in the paper ("input" = the paper's input, goal and instructions so far joined): the
    # T5's encoder reads the goal alone and its decoder writes the whole plan, so the
    # instructions so far are the decoder's own earlier tokens. The same pi_de(g_j | g_1:j-1, I),
    # learnt from one example per plan (slhsp.models.plan_describer). A retrieval describer
    # has no T5 and ignores it
    history: Literal["input", "decoder"] = Field(
        "input", description="where the T5 reads the instructions so far: input or decoder"
    )

    @model_validator(mode="after")
    def _retrieval_is_open_loop(self) -> DescriberConfig:
        if self.history == "decoder" and self.grounded and self.kind == "t5":
            raise ValueError(
                "describer.history=decoder is a T5 that reads the goal alone, with no grounding: "
                "set describer.history=input for a grounded describer"
            )
        if self.kind == "retrieval" and self.grounded:
            raise ValueError(
                "describer.kind=retrieval plans from the goal and the plan so far only: "
                "set describer.grounded=false (or describer.kind=t5)"
            )
        if self.kind != "retrieval" and self.affordances:
            raise ValueError(
                "describer.affordances is read by the retrieval describer only: set "
                "describer.kind=retrieval (or describer.affordances=false)"
            )
        return self


class TrainerConfig(_Section):
    """The generic training loop."""

    device: str = Field("cpu", description="torch device (cpu, cuda)")
    # 0: the cores other processes leave free when the run starts (slhsp.machine.torch_threads),
    # shared by the torchrun ranks of this machine, at least 1; or OMP_NUM_THREADS when set
    num_threads: int = Field(0, ge=0, description="torch CPU threads (0: one per free core)")
    checkpoint_every: int = Field(200, ge=1, description="optimisation steps between checkpoints")
    log_every: int = Field(20, ge=1, description="optimisation steps between log lines")
    progress: bool = Field(True, description="show progress bars")
    tensorboard: bool = Field(True, description="write TensorBoard event files")
    # the describer needs no other stage: on a CPU with >= 2 free threads, train it in a second
    # process (half the threads each) while the other stages train (slhsp.training.concurrent)
    parallel_describer: bool = Field(
        False, description="train the describer in a second process beside the other stages"
    )
    # CPU training kernels (slhsp.models.dropout, torch's fused AdamW): the same computation,
    # other dropout masks; false, false: torch's dropout and loop AdamW, as runs before session 15
    fast_dropout: bool = Field(
        True, description="CPU dropout masks from 15-bit slices of 64-bit random draws"
    )
    fused_optimizer: bool = Field(True, description="torch's fused AdamW kernel")
    # not in the paper: bfloat16 mixed precision of training steps (slhsp.training.precision);
    # auto: bf16 where the device computes it natively (AVX-512 BF16 / AMX CPUs), else fp32
    precision: Literal["fp32", "bf16", "auto"] = Field(
        "fp32", description="training arithmetic: fp32, bf16 (autocast) or auto"
    )


class AgentConfig(_Section):
    """The hierarchical policy at inference."""

    sample_skill: bool = Field(False, description="sample z from the prior (False: its mean)")
    # null: the threshold the separator stage chose (RUN/boundary.json)
    boundary_threshold: float | None = Field(
        None, gt=0, lt=1, description="separator probability above which a subtask ends"
    )
    max_subtask_steps: int = Field(60, ge=1, description="steps before a subtask is abandoned")
    max_subtasks: int = Field(25, ge=1, description="instructions before the plan is cut")
    # not in the paper (describer.history=decoder only): the plan written at the start is the
    # best of a beam search over whole plans, not the greedy instruction after instruction
    plan_beams: int = Field(1, ge=1, description="beams of a whole-plan search (1: greedy)")
    # not in the paper (grounded describers only): an instruction that has just ended ok is not
    # written again, its best other beam candidate is (2 of ALFRED train's 120,253 consecutive
    # plan-text pairs repeat; a describer that repeats a finished step loops until max_subtasks)
    repeat_after_ok: bool = Field(
        False, description="grounded describer: may write again an instruction that ended ok"
    )
    # ALFRED's interface: an interaction names a mask on the current frame, so it can only act
    # on what the agent sees; here the object class of an interaction is one the observation
    # shows (where the environment can read them: EnvSpec.seen_arguments). An unseen class
    # always failed (what is in reach is seen); false: any class, as before session 14
    arguments_in_view: bool = Field(
        True, description="interactions act only on object classes the observation shows"
    )
    # not in the paper: the object class of an interaction is also one the action can act on
    # (EnvSpec.affordances; ALFRED: PickupObject a movable class, PutObject a receptacle,
    # Open/Close an openable, Toggle a toggleable, Slice a sliceable one), where any such class
    # is in view; every interaction of the expert's demonstrations is one of them
    arguments_afford: bool = Field(
        False, description="interactions act only on object classes the action applies to"
    )
    # not in the paper: of those, a class the current instruction names (EnvSpec.named_arguments;
    # ALFRED: the classes its words can mean, envs/alfred/mentions.py), where one is allowed;
    # the paper's decoder reads the instruction only through the skill z. A flat policy's one
    # instruction is the goal, no step instruction: the rule leaves it alone (session 32)
    arguments_named: bool = Field(
        False, description="interactions act on an object class the instruction names"
    )
    # not in the paper: a movement the observation shows would fail is not chosen, the policy's
    # best other action is (EnvSpec.possible_actions; ALFRED: MoveAhead with no free floor
    # ahead, LookUp / LookDown past the camera's limits). Each failed action counts towards
    # ALFRED's 10 failures that end an episode; the paper's decoder has no such rule
    feasible_moves: bool = Field(
        False, description="movements the observation shows would fail are not chosen"
    )
    # not in the paper ("separator" = the paper: the separator ends every subtask): a "Go to"
    # the policy walks (no navigator) ends, before its next action, once the observation shows
    # in reach the object the next planned instruction acts on (EnvSpec.shows_in_reach;
    # ALFRED: the first class it names that the agent does not hold): "in_reach" beside the
    # separator, "in_reach_only" in its place for every Go to whose next instruction names an
    # object (such a Go to otherwise walks to agent.max_subtask_steps). The paper's separator
    # reads the goal, not the instructions: it cannot know what a Go to is for
    arrival: Literal["separator", "in_reach", "in_reach_only"] = Field(
        "separator", description="what ends a Go to the policy walks"
    )
    # not in the paper: a "Go to" (walked or navigated) that ends with the observation showing
    # out of reach what the next planned instruction acts on (EnvSpec.shows_in_reach reads
    # False) is followed by another place: the describer writes that step again, never a Go to
    # that ended out of reach there, at most this many times in a row (0: off). The paper's
    # describer writes its plan before the first step and never learns that a place was wrong
    replan_unreached: int = Field(
        0, ge=0, le=5, description="other places tried after a Go to that ends out of reach"
    )
    # not in the paper: with a navigator (+nav), a "Go to" whose object the navigator finds
    # nowhere in the scene (navigator_refused "absent") is not handed to the policy; the
    # describer writes another instruction in its place (never that text), at most
    # 3 times in a row (evaluation.supervision.MAX_REPLANS). The navigator reads the scene
    # already; the describer learns only that the step cannot be done
    replan_absent: bool = Field(
        False, description="+nav: the describer rewrites a Go to of an object the scene lacks"
    )
    # not in the paper: replan_absent for the other steps too. With a navigator, a step that
    # acts on an object the scene holds none of now (a slice before any slicing, a butter knife
    # where there is only a knife) is rewritten by the describer before the Go to leads to
    # it, or in its place when no Go to comes before it; Go tos as with replan_absent
    replan_steps: bool = Field(
        False,
        description="+nav: replan_absent for every step, interactions included",
    )


class Config(_Section):
    """Everything a run needs; written to the run folder as ``config.yaml``."""

    seed: int = Field(0, description="seed of every random choice in the run")
    method: str = Field(
        "slhsp", description="what to train: SLHSP, a baseline (paper 4.2) or a plugin's method"
    )
    data: DataConfig = Field(default_factory=DataConfig)
    model: ModelConfig = Field(default_factory=ModelConfig)
    separator: SeparatorConfig = Field(default_factory=SeparatorConfig)
    skills: SkillsConfig = Field(default_factory=SkillsConfig)
    prior: PriorConfig = Field(default_factory=PriorConfig)
    describer: DescriberConfig = Field(default_factory=DescriberConfig)
    policy: PolicyConfig = Field(default_factory=PolicyConfig)
    labeler: DescriberConfig = Field(default_factory=DescriberConfig)
    trainer: TrainerConfig = Field(default_factory=TrainerConfig)
    agent: AgentConfig = Field(default_factory=AgentConfig)

    @field_validator("method")
    @classmethod
    def _known_method(cls, value: str) -> str:
        return _registered(value, "method", method_names())

    @model_validator(mode="after")
    def _whole_plans_need_a_plan_describer(self) -> Config:
        writes_plans = self.describer.kind == "t5" and self.describer.history == "decoder"
        if self.agent.plan_beams > 1 and not writes_plans:
            raise ValueError(
                "agent.plan_beams > 1 searches over whole plans, which only a T5 describer "
                "with describer.history=decoder writes; set agent.plan_beams=1"
            )
        return self


class ConfigError(ValueError):
    """A preset, file or override does not give a valid configuration."""


def preset_names() -> list[str]:
    """Names of the presets shipped with the package."""
    folder = resources.files("slhsp") / "configs"
    return sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))


def load_config(preset_or_file: str | None = None, overrides: Iterable[str] = ()) -> Config:
    """Defaults, then a preset name or YAML file, then dotted ``key=value`` overrides."""
    values: dict[str, Any] = {}
    if preset_or_file:
        values = _read_yaml(preset_or_file)
    for item in overrides:
        key, value = _parse_override(item)
        _assign(values, key, value)
    try:
        return Config.model_validate(values)
    except ValidationError as error:
        source = preset_or_file or "defaults"
        raise ConfigError(f"invalid configuration ({source}):\n{error}") from error


def save_config(config: Config, path: str | Path) -> None:
    """Write the resolved configuration as YAML."""
    Path(path).write_text(yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False))


BASELINE_SECTIONS = {"policy": "skills", "labeler": "describer"}
"""The baselines' own sections, and the SLHSP section each was read from before they existed."""


def read_run_config(path: str | Path) -> Config:
    """Read a configuration written by ``save_config``.

    A run folder written before the baselines had their own sections (``policy``,
    ``labeler``) gets them from the sections they were trained with (``skills``,
    ``describer``), with a warning that says so.
    """
    values = _read_yaml(str(path))
    missing = [new for new in BASELINE_SECTIONS if new not in values]
    if missing and values.get("method", "slhsp") != "slhsp":
        for new in missing:
            old = dict(values.get(BASELINE_SECTIONS[new]) or {})
            fields = (PolicyConfig if new == "policy" else DescriberConfig).model_fields
            values[new] = {key: value for key, value in old.items() if key in fields}
        warnings.warn(
            f"{path}: written before the baselines' own config sections; its "
            + ", ".join(f"{new} settings are read from {BASELINE_SECTIONS[new]}" for new in missing)
            + " (what it was trained with)",
            stacklevel=2,
        )
    try:
        return Config.model_validate(values)
    except ValidationError as error:
        raise ConfigError(f"invalid configuration ({path}):\n{error}") from error


def _read_yaml(preset_or_file: str, depth: int = 0) -> dict[str, Any]:
    """A preset or YAML file's values; ``base: PRESET_OR_FILE`` in it reads that one first and
    lays these values over it (sections merged key by key)."""
    values = _read_one_yaml(preset_or_file)
    base = values.pop(BASE_KEY, None)
    if base is None:
        return values
    if not isinstance(base, str) or depth >= MAX_BASE_DEPTH:
        raise ConfigError(
            f"{preset_or_file}: {BASE_KEY} names one preset or YAML file "
            f"(at most {MAX_BASE_DEPTH} deep)"
        )
    folder = Path(preset_or_file).parent
    relative = folder / base
    source = str(relative) if not Path(base).is_absolute() and relative.is_file() else base
    return _merged(_read_yaml(source, depth + 1), values)


BASE_KEY, MAX_BASE_DEPTH = "base", 4


def _merged(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` laid on it, mappings merged key by key."""
    out = dict(base)
    for key, value in over.items():
        below = out.get(key)
        if isinstance(value, Mapping) and isinstance(below, Mapping):
            out[key] = _merged(dict(below), value)
        else:
            out[key] = value
    return out


def _read_one_yaml(preset_or_file: str) -> dict[str, Any]:
    path = Path(preset_or_file)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ConfigError(f"{path}: no such config file")
        text = path.read_text()
    else:
        preset = resources.files("slhsp") / "configs" / f"{preset_or_file}.yaml"
        if not preset.is_file():
            raise ConfigError(
                f"unknown preset {preset_or_file!r}; presets: {', '.join(preset_names())}, "
                "or give a path to a YAML file"
            )
        text = preset.read_text()
    try:
        values = yaml.safe_load(text) or {}
    except yaml.YAMLError as error:
        raise ConfigError(f"{preset_or_file}: not valid YAML: {error}") from error
    if not isinstance(values, Mapping):
        raise ConfigError(f"{preset_or_file}: a config file holds a mapping")
    return dict(values)


def _parse_override(item: str) -> tuple[str, Any]:
    key, sep, raw = item.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"override {item!r} is not key=value (e.g. skills.beta=0.02)")
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as error:
        raise ConfigError(f"override {item!r}: value is not valid YAML") from error
    return key.strip(), value


def _assign(values: dict[str, Any], dotted: str, value: Any) -> None:
    node = values
    parts = dotted.split(".")
    section: type[BaseModel] = Config
    for depth, part in enumerate(parts[:-1]):
        field = section.model_fields.get(part)
        annotation = getattr(field, "annotation", None) if field else None
        if get_origin(annotation) is dict:  # data.valid.valid_seen=PATH: the rest is one key
            entries = node.get(part)
            node[part] = dict(entries) if isinstance(entries, Mapping) else {}
            node[part][".".join(parts[depth + 1 :])] = value
            return
        if not (isinstance(annotation, type) and issubclass(annotation, BaseModel)):
            raise ConfigError(f"override {dotted!r}: {part!r} is not a config section")
        section = annotation
        node = node.setdefault(part, {})
    if parts[-1] not in section.model_fields:
        known = ", ".join(section.model_fields)
        raise ConfigError(f"override {dotted!r}: unknown key {parts[-1]!r} (known: {known})")
    node[parts[-1]] = value
