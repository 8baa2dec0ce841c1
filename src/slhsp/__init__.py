"""slhsp: self-supervised skill learning for semi-supervised long-horizon instruction following.

The package follows the data: environments (``envs``) produce episodes (``data``); the sparse
split decides which keep their annotations; training stages (``training``) fit the networks
(``models``); the hierarchical agent (``agent``) acts; ``evaluation`` measures it.
"""

__version__ = "0.1.0"
