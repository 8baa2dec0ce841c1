"""The ``slhsp`` command: one sub-command per verb, each parsed here and run by the library.

Each verb lives in its own module of this package (``data``, ``sim``, ``train``, ...), which
registers its commands on the shared application; heavy imports happen inside the commands so
that ``slhsp --help`` stays fast.
"""

from __future__ import annotations

import logging
import sys

import typer

from slhsp.cli import data, demo, evaluate, experiment, plot, sim, train

app = typer.Typer(
    name="slhsp",
    help="Self-supervised skill learning for semi-supervised long-horizon instruction following.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode="markdown",  # a docstring's paragraphs wrap to the terminal
)
for module in (data, sim, train, evaluate, experiment, plot, demo):
    module.register(app)


@app.callback()
def _options(
    quiet: bool = typer.Option(False, "--quiet", help="print only warnings and errors"),
) -> None:
    """Self-supervised skill learning for semi-supervised long-horizon instruction following."""
    logger = logging.getLogger("slhsp")  # the library's messages, not other packages'
    logger.setLevel(logging.WARNING if quiet else logging.INFO)
    if not any(isinstance(h, _Stderr) for h in logger.handlers):
        logger.addHandler(_Stderr())


class _Stderr(logging.Handler):
    """Writes each message to the ``sys.stderr`` of the moment (a test runner swaps it)."""

    def emit(self, record: logging.LogRecord) -> None:
        """One line on stderr."""
        print(record.getMessage(), file=sys.stderr, flush=True)


def main() -> None:
    """Entry point of the ``slhsp`` console command."""
    app()
