"""The environments online evaluation steps, built by name (picklable, for worker processes).

``EnvironmentSpec("alfred", alfred_root, navigator).make(n)`` gives n symbolic ALFRED
environments that share one scene library (scenes and initial states are built once per
process) and navigate with ``navigator`` (``pose``, ``scene`` or ``expert``);
``"babyai"`` gives BabyAI environments; ``"synthetic"`` the synthetic test environment.
"""

from __future__ import annotations

from dataclasses import dataclass

from slhsp.envs.base import Environment

ENVIRONMENTS = ("alfred", "babyai", "synthetic")
NAVIGATORS = ("pose", "scene", "expert")
"""The "+nav" navigators (ALFRED's; the others have none): see :mod:`slhsp.envs.alfred.env`."""


@dataclass(frozen=True)
class EnvironmentSpec:
    """Which environment to build (``alfred_root``: ALFRED's data root, else $SLHSP_ALFRED)."""

    name: str
    alfred_root: str | None = None
    navigator: str = "pose"

    def __post_init__(self) -> None:
        if self.name not in ENVIRONMENTS:
            raise ValueError(
                f"no online environment {self.name!r}; known: {', '.join(ENVIRONMENTS)}"
            )
        if self.navigator not in NAVIGATORS:
            raise ValueError(
                f"unknown navigator {self.navigator!r}; known: {', '.join(NAVIGATORS)}"
            )

    def make(self, count: int) -> list[Environment]:
        """``count`` independent environments (ALFRED: sharing one scene library)."""
        if self.name == "alfred":
            from slhsp.envs.alfred import AlfredEnv, SceneLibrary

            library = SceneLibrary(self.alfred_root)
            return list(AlfredEnv.many(count, library, navigator=self.navigator))
        if self.name == "babyai":
            from slhsp.envs.babyai import BabyAIEnv

            return [BabyAIEnv() for _ in range(count)]
        from slhsp.training.synthetic import SyntheticEnv

        return [SyntheticEnv() for _ in range(count)]

    @property
    def has_navigator(self) -> bool:
        """Whether "+nav" means anything here (symbolic ALFRED's navigators; BabyAI has none)."""
        return self.name == "alfred"

    def check(self) -> None:
        """Fail early, with a clear message, when the environment's data is missing."""
        if self.name == "alfred":
            from slhsp.envs.alfred.paths import resolve_root

            resolve_root(self.alfred_root)
