"""The language-conditioned skill prior p_rho(z | g): a diagonal Gaussian from an instruction.

The instruction alone goes through the language encoder; its token features are mean-pooled
and mapped to a Gaussian over z. It is trained (Algorithm 2, Eq. 6) to match the frozen skill
encoder's posterior of the instruction's segment: loss = KL(q_phi(z | s_m:n) || p_rho(z | g)),
analytic for diagonal Gaussians.

Beyond the paper (``prior.observation``): p_rho(z | g, o_m) also reads the observation at the
subtask's first step, encoded as the skill decoder encodes observations; the pooled text and
the observation vector are joined by a small MLP before the Gaussian head. The loss is the same.
``prior.observation_dropout`` zeroes the whole observation vector of that share of the training
examples, so that the prior cannot lean on the observation alone (it overfits without).

Beyond the paper (``prior.following``): p_rho(z | g_j, g_j+1) reads the instruction and the
planned one after it, joined by the end-of-text token (:func:`prior_inputs`; the last
instruction of a plan reads itself alone). A "Go to the desk" followed by "Pick up the clock"
can then mean the side of the desk where the clock is, which q's segment shows.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torch.distributions import Normal

from slhsp.config import ModelConfig
from slhsp.envs.base import ObservationSpec
from slhsp.models.blocks import GaussianHead, gaussian_kl, masked_mean
from slhsp.models.language import LanguageEncoder
from slhsp.models.loss import LossOutput
from slhsp.models.observation import build_observation_encoder


class SkillPrior(nn.Module):
    """p_rho: instruction tokens (and, with ``observation``, the start observation) -> Normal
    over z."""

    def __init__(
        self,
        vocab_size: int,
        config: ModelConfig,
        observation: ObservationSpec | None = None,
        observation_dropout: float = 0.0,
        following: bool = False,
    ) -> None:
        super().__init__()
        self.observation_dropout = observation_dropout
        self.reads_following = following  # p(z | g_j, g_j+1): texts from prior_inputs
        self.language = LanguageEncoder(vocab_size, config)
        self.head = GaussianHead(config.d_model, config.z_dim)
        self.observation = (
            build_observation_encoder(observation, config.d_model) if observation else None
        )
        width = config.d_model
        self.join = (
            nn.Sequential(nn.Linear(2 * width, width), nn.GELU(), nn.LayerNorm(width))
            if observation
            else None
        )

    @property
    def reads_observation(self) -> bool:
        """Whether the prior is p(z | g, o_m)."""
        return self.observation is not None

    def forward(self, text: Tensor, text_mask: Tensor, observation: Tensor | None = None) -> Normal:
        """The skill distribution of each instruction (at its start observation)."""
        # text, text_mask: [B, L]; observation: [B, *obs] -> Normal [B, Z]
        pooled = masked_mean(self.language(text, text_mask), text_mask)
        if self.observation is not None:
            if observation is None:
                raise ValueError("this skill prior reads the observation at the subtask's start")
            assert self.join is not None
            seen = self.observation(observation)
            if self.training and self.observation_dropout > 0:  # whole vectors: "not seen"
                keep = torch.rand(seen.shape[0], 1, device=seen.device) >= self.observation_dropout
                seen = seen * keep
            pooled = self.join(torch.cat([pooled, seen], dim=-1))
        return self.head(pooled)

    def loss(self, prior: Normal, posterior_mean: Tensor, posterior_std: Tensor) -> LossOutput:
        """Eq. 6 summed over instructions: KL(q || p) with q's parameters given (unit: a skill)."""
        # posterior_mean, posterior_std: [B, Z]
        kl = gaussian_kl(Normal(posterior_mean, posterior_std), prior)  # [B]
        distance = (prior.mean - posterior_mean).pow(2).sum(-1).sqrt()
        return LossOutput(
            total=kl.sum(), count=float(kl.shape[0]), metrics={"mean_distance": distance.sum()}
        )


FOLLOWED_BY = " </s> "
"""Between an instruction and the next one in the text of a prior that reads both."""


def prior_input(instruction: str, following: str | None, reads_following: bool) -> str:
    """The text a prior reads for ``instruction`` when ``following`` is planned after it."""
    if not reads_following or not following:
        return instruction
    return f"{instruction}{FOLLOWED_BY}{following}"


def prior_inputs(instructions: Sequence[str], reads_following: bool) -> list[str]:
    """The texts a prior reads for each instruction of one plan, in order."""
    after: list[str | None] = [*instructions[1:], None]
    return [prior_input(g, f, reads_following) for g, f in zip(instructions, after, strict=True)]


def prior_of_batch(prior: SkillPrior, batch: dict[str, Tensor]) -> Normal:
    """The prior's distribution of a collated prior batch (``collate_prior``)."""
    return prior(batch["text"], batch["text_mask"], batch.get("observation"))
