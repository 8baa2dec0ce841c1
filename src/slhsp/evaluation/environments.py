"""The environments online evaluation steps, named so that worker processes can rebuild them.

``EnvironmentSpec(name, root, navigator).make(n)`` gives n environments of the registered
environment ``name`` (:func:`slhsp.registry.find_env`): ALFRED's share one scene library and
navigate with ``navigator`` (``pose``, ``scene`` or ``expert``; "" for the environment's
default); BabyAI has no navigator.
"""

from __future__ import annotations

from dataclasses import dataclass

from slhsp.envs.base import Environment
from slhsp.envs.spec import EnvSpec
from slhsp.registry import find_env


@dataclass(frozen=True)
class EnvironmentSpec:
    """Which environment to build (``root``: its data root, e.g. ALFRED's; else its default)."""

    name: str
    root: str | None = None
    navigator: str = ""

    def __post_init__(self) -> None:
        spec = self.spec
        if self.navigator and self.navigator not in spec.navigators:
            known = ", ".join(spec.navigators) or "none"
            raise ValueError(f"unknown navigator {self.navigator!r}; known: {known}")

    @property
    def spec(self) -> EnvSpec:
        """The environment's record."""
        return find_env(self.name)

    def make(self, count: int) -> list[Environment]:
        """``count`` independent environments."""
        return self.spec.environments(count, self.root, self.navigator)

    @property
    def has_navigator(self) -> bool:
        """Whether "+nav" means anything here."""
        return self.spec.has_navigator

    def check(self) -> None:
        """Fail early, with a clear message, when the environment's data is missing."""
        self.spec.check(self.root)
