"""Every ``slhsp`` command in the README's and docs' shell blocks runs, on tiny data.

The commands are read from the ```` ```bash ```` blocks, scaled down (a few episodes and trials,
the ``tiny`` preset, one seed, ``--limit``, one worker) and run in a scratch folder in the
order data -> train -> evaluate -> sim -> experiment, so that a run a later command reads was
made by an earlier one (a ``--features ROOT`` is given synthetic ResNet-18 features of the
trials it reads). Experiments run as ``--dry-run`` here (their planning, configuration
and stores) and in full in the slow test. Shell lines that are not ``slhsp`` commands (``make``,
``source``, ``export``) are left out; ``export SLHSP_ALFRED=...`` is what the test sets.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from typer.testing import CliRunner

from slhsp.cli import app
from tests.envs.alfred.feature_fixtures import with_feature_root

REPO = Path(__file__).resolve().parents[1]
DOCUMENTS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
ORDER = ("data", "train", "evaluate", "sim", "experiment", "plot", "demo")
SIZES = {"--episodes": "8", "--seeds": "1", "--workers": "1"}
PRESETS = {"cpu", "paper", "babyai", "demo"}
BEYOND = {
    "cpu-plus": ["data.step_texts=templates"],
    "cpu-scene": [
        "data.step_texts=templates",
        "separator.hindsight=true",
        "data.renavigated=data/alfred/train-scene.npz",
        "describer.delexicalize=true",
    ],
}
BEYOND["cpu-retrieval"] = [
    *BEYOND["cpu-scene"],
    "describer.kind=retrieval",
    "describer.affordances=true",
    "agent.replan_steps=true",
]
BEYOND["cpu-beyond"] = [
    *BEYOND["cpu-retrieval"],
    "agent.arrival=in_reach_only",
    "agent.arguments_afford=true",
    "agent.arguments_named=true",
    "agent.replan_unreached=2",
    "agent.feasible_moves=true",
    "agent.max_subtask_steps=100",
]
"""Presets beyond the paper: trained as tiny with their own settings."""


def documented_commands() -> list[tuple[str, list[str]]]:
    """(where, argv) of every ``slhsp`` command in the documents' shell blocks."""
    found = []
    for document in DOCUMENTS:
        text = document.read_text()
        for block in re.findall(r"```(?:bash|sh)\n(.*?)```", text, re.S):
            for line in block.replace("\\\n", " ").splitlines():
                line = line.split("  #")[0].strip()
                for words in _expand(line):
                    found.append((f"{document.name}: {' '.join(words)}", words))
    return found


def _expand(line: str) -> list[list[str]]:
    """The ``slhsp`` argvs of one shell line (a ``for ... do ...; done`` loop unrolled)."""
    loop = re.fullmatch(r"for (\w+) in (.+?); do (.+?); done", line)
    if loop:
        name, values, body = loop.groups()
        return [w for v in values.split() for w in _expand(body.replace(f"${name}", v))]
    words = shlex.split(line) if line else []
    while words and re.fullmatch(r"\w+=\S*", words[0]):  # OMP_NUM_THREADS=1 slhsp ...
        words = words[1:]
    return [words[1:]] if words[:1] == ["slhsp"] else []


def scaled(words: list[str], trial: str) -> list[str]:
    """The command with tiny sizes, the tiny preset and the options a test run needs."""
    out, extra = [], []
    for i, word in enumerate(words):
        previous = words[i - 1] if i else ""
        if previous in SIZES:
            word = SIZES[previous]
        elif previous in ("--config", "--preset") and word in PRESETS:
            word = "tiny"
        elif previous == "--config" and word in BEYOND:
            word, extra = "tiny", BEYOND[word]
        elif "..." in word:
            word = trial
        out.append(word)
    verb = out[0]
    if verb == "data" and out[1] == "alfred":
        out += ["--limit", "6", "--skip-bad", "--workers", "1"]
    if verb == "evaluate" or (verb == "sim" and out[1] in ("replay", "ceiling")):
        out += ["--limit", "3", "--workers", "1"]
    if verb == "evaluate":
        out += ["--no-progress"]
    if verb == "train":
        out += ["trainer.num_threads=1", "trainer.progress=false", *extra]
    if verb == "experiment":
        out += ["--limit", "2", "--workers", "1", "--no-progress"]
    return out


def run_documented(tmp_path: Path, alfred_root: Path, experiments: str) -> list[str]:
    """Run every documented command in order; the failures ("where: output")."""
    commands = documented_commands()
    assert len(commands) > 20  # the extraction found the documents' commands
    first = next(p for p in sorted((alfred_root / "json_2.1.0" / "valid_unseen").glob("*/*")))
    trial = f"{first.parent.name}/{first.name}"
    failures = []
    for where, words in sorted(commands, key=lambda c: ORDER.index(c[1][0])):
        argv = with_feature_root(scaled(words, trial), alfred_root, tmp_path)  # --features ROOT
        if argv[0] == "experiment":
            if experiments == "none":
                continue
            if experiments == "dry-run" or _needs_a_cluster(argv):
                argv.append("--dry-run")
        if argv[0] == "demo":
            continue  # `make demo` / `slhsp demo`: tests/experiments/test_demo.py runs it
        result = CliRunner().invoke(app, argv)
        if result.exit_code != 0:
            failures.append(f"{where}\n  ran: slhsp {shlex.join(argv)}\n{result.output[-600:]}")
    return failures


def _needs_a_cluster(argv: list[str]) -> bool:
    """An experiment on a Ray cluster or SLURM (documented, planned here, never run)."""
    launcher = argv[argv.index("--launcher") + 1] if "--launcher" in argv else "local"
    return "--ray-address" in argv or launcher == "slurm"


@pytest.fixture
def workspace(tmp_path: Path, alfred_root: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SLHSP_ALFRED", str(alfred_root))
    return tmp_path


@pytest.mark.alfred
def test_every_documented_command_runs_on_tiny_data(workspace: Path, alfred_root: Path) -> None:
    failures = run_documented(workspace, alfred_root, experiments="dry-run")
    assert not failures, "\n\n".join(failures)


@pytest.mark.slow
@pytest.mark.alfred
def test_every_documented_experiment_runs_on_tiny_data(workspace: Path, alfred_root: Path) -> None:
    failures = run_documented(workspace, alfred_root, experiments="full")
    assert not failures, "\n\n".join(failures)


def test_the_extraction_reads_loops_and_environment_prefixes() -> None:
    assert _expand("for s in a b; do slhsp data x --split $s; done") == [
        ["data", "x", "--split", "a"],
        ["data", "x", "--split", "b"],
    ]
    assert _expand("OMP_NUM_THREADS=1 slhsp train --config cpu") == [["train", "--config", "cpu"]]
    assert _expand("make test") == []
