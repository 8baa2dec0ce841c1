"""The environments online evaluation steps, built by name (picklable, for worker processes).

``EnvironmentSpec("alfred", alfred_root).make(n)`` gives n symbolic ALFRED environments that
share one scene library (scenes and initial states are built once per process);
``"babyai"`` gives BabyAI environments; ``"synthetic"`` the synthetic test environment.
"""

from __future__ import annotations

from dataclasses import dataclass

from slhsp.envs.base import Environment

ENVIRONMENTS = ("alfred", "babyai", "synthetic")


@dataclass(frozen=True)
class EnvironmentSpec:
    """Which environment to build (``alfred_root``: ALFRED's data root, else $SLHSP_ALFRED)."""

    name: str
    alfred_root: str | None = None

    def __post_init__(self) -> None:
        if self.name not in ENVIRONMENTS:
            raise ValueError(
                f"no online environment {self.name!r}; known: {', '.join(ENVIRONMENTS)}"
            )

    def make(self, count: int) -> list[Environment]:
        """``count`` independent environments (ALFRED: sharing one scene library)."""
        if self.name == "alfred":
            from slhsp.envs.alfred import AlfredEnv, SceneLibrary

            return list(AlfredEnv.many(count, SceneLibrary(self.alfred_root)))
        if self.name == "babyai":
            from slhsp.envs.babyai import BabyAIEnv

            return [BabyAIEnv() for _ in range(count)]
        from slhsp.training.synthetic import SyntheticEnv

        return [SyntheticEnv() for _ in range(count)]

    def check(self) -> None:
        """Fail early, with a clear message, when the environment's data is missing."""
        if self.name == "alfred":
            from slhsp.envs.alfred.paths import resolve_root

            resolve_root(self.alfred_root)
