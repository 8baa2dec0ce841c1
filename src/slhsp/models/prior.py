"""The language-conditioned skill prior p_rho(z | g): a diagonal Gaussian from an instruction.

The instruction alone goes through the language encoder; its token features are mean-pooled
and mapped to a Gaussian over z. It is trained (Algorithm 2, Eq. 6) to match the frozen skill
encoder's posterior of the instruction's segment: loss = KL(q_phi(z | s_m:n) || p_rho(z | g)),
analytic for diagonal Gaussians.
"""

from __future__ import annotations

from torch import Tensor, nn
from torch.distributions import Normal

from slhsp.config import ModelConfig
from slhsp.models.blocks import GaussianHead, gaussian_kl, masked_mean
from slhsp.models.language import LanguageEncoder
from slhsp.models.loss import LossOutput


class SkillPrior(nn.Module):
    """p_rho: instruction tokens -> Normal over z."""

    def __init__(self, vocab_size: int, config: ModelConfig) -> None:
        super().__init__()
        self.language = LanguageEncoder(vocab_size, config)
        self.head = GaussianHead(config.d_model, config.z_dim)

    def forward(self, text: Tensor, text_mask: Tensor) -> Normal:
        """The skill distribution of each instruction."""
        # text, text_mask: [B, L] -> Normal [B, Z]
        return self.head(masked_mean(self.language(text, text_mask), text_mask))

    def loss(self, prior: Normal, posterior_mean: Tensor, posterior_std: Tensor) -> LossOutput:
        """Eq. 6 summed over instructions: KL(q || p) with q's parameters given (unit: a skill)."""
        # posterior_mean, posterior_std: [B, Z]
        kl = gaussian_kl(Normal(posterior_mean, posterior_std), prior)  # [B]
        distance = (prior.mean - posterior_mean).pow(2).sum(-1).sqrt()
        return LossOutput(
            total=kl.sum(), count=float(kl.shape[0]), metrics={"mean_distance": distance.sum()}
        )
