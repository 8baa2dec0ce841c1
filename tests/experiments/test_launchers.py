"""Sweeps dispatched as Ray tasks and submitit jobs: the same files as local ones, failures,
busy runs, missing extras and the command's launcher options."""

from __future__ import annotations

import logging
import pickle
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml
from typer.testing import CliRunner

import slhsp
from slhsp.cli import app
from slhsp.envs.babyai.spec import BabyAIData
from slhsp.experiments import catalog, launchers, sweep
from slhsp.experiments.launchers import (
    LauncherError,
    RayLauncher,
    SubmititLauncher,
    portable,
    trace_line,
)
from slhsp.experiments.registry import EvalSpec, RunSpec
from slhsp.experiments.setup import Setup
from slhsp.experiments.sweep import Experiment, run_experiment, run_jobs
from slhsp.experiments.tables import write_table4
from slhsp.log import Log

SMALL = BabyAIData(level="MiniBossLevel", train_episodes=20, valid_episodes=6)
SIZES = ["--babyai-level", SMALL.level, "--babyai-train", "20", "--babyai-valid", "6"]
TABLES = ("table4.csv", "table4.md")


def two_seeds(env: str, seeds: Sequence[int]) -> list[EvalSpec]:
    """SLHSP at 10 % offline, one run per seed (rows of Table 4)."""
    return [EvalSpec(RunSpec("slhsp", 10, 10, seed), "valid", "offline") for seed in seeds]


TOY = Experiment("toy", "SLHSP 10 % offline v_exact, per seed", two_seeds, write_table4)


@pytest.fixture(scope="module")
def preset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``tiny`` with one torch thread: the same arithmetic in every process (not the cores
    left free, which differ between a test process and a fresh worker)."""
    values = yaml.safe_load((Path(slhsp.__file__).parent / "configs" / "tiny.yaml").read_text())
    values["trainer"]["num_threads"] = 1
    path = tmp_path_factory.mktemp("preset") / "tiny1.yaml"
    path.write_text(yaml.safe_dump(values))
    return path


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One folder of episode stores for every sweep here (made by the first)."""
    return tmp_path_factory.mktemp("data")


@pytest.fixture
def toy() -> Iterator[None]:
    """``slhsp experiment toy``: the two-seed sweep, known to the command."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setitem(catalog.EXPERIMENTS, TOY.name, TOY)
        yield


def command(out: Path, preset: Path, data: Path, *more: str) -> list[str]:
    """``slhsp experiment toy`` on the tiny data, two seeds, one worker."""
    return [
        "experiment", TOY.name, "--env", "babyai", "--preset", str(preset), "--seeds", "2",
        "--out", str(out), "--data", str(data), *SIZES, "--workers", "1", "--no-progress", *more,
    ]  # fmt: skip


def setup_for(out: Path, preset: Path, data: Path) -> Setup:
    """What ``command`` asks for, as a setup (the same run folders and tables)."""
    return Setup(
        env="babyai", preset=str(preset), seeds=2, out=out, workers=1, data_dir=data,
        data_settings=SMALL.settings(), progress=False,
    )  # fmt: skip


def tables(setup: Setup) -> dict[str, bytes]:
    """The toy sweep's CSV and Markdown files."""
    folder = sweep.output_folder(TOY, setup)
    return {name: (folder / name).read_bytes() for name in TABLES}


@pytest.fixture(scope="module")
def local_tables(
    tmp_path_factory: pytest.TempPathFactory, preset: Path, data: Path
) -> dict[str, bytes]:
    """The files of the sweep done the default way: here, one run after another."""
    out = tmp_path_factory.mktemp("local")
    with pytest.MonkeyPatch.context() as patch:
        patch.setitem(catalog.EXPERIMENTS, TOY.name, TOY)
        result = CliRunner().invoke(app, command(out, preset, data, "--launcher", "local"))
    assert result.exit_code == 0, result.output
    files = tables(setup_for(out, preset, data))
    assert b"| 10 % seg + 10 % ann | - |" not in files["table4.md"]  # both seeds filled in
    return files


@pytest.mark.usefixtures("toy")
def test_submitit_jobs_give_the_files_of_a_local_sweep(
    local_tables: dict[str, bytes], preset: Path, data: Path, tmp_path: Path
) -> None:
    arguments = command(tmp_path, preset, data, "--launcher", "submitit-local")
    result = CliRunner().invoke(app, arguments)
    assert result.exit_code == 0, result.output
    assert tables(setup_for(tmp_path, preset, data)) == local_tables
    assert "trained 8 stage(s) in 2 run(s), computed 2 evaluation(s)" in result.output
    for seed in (0, 1):
        assert f"slhsp-seg10-ann10-s{seed}: submitted as job" in result.output
        assert f"slhsp-seg10-ann10-s{seed}: finished: 4 stage(s) trained" in result.output
    assert list((tmp_path / "babyai-tiny1" / "toy" / "slurm").glob("*_log.err"))


def test_ray_tasks_give_the_files_of_a_local_sweep(
    local_tables: dict[str, bytes], preset: Path, data: Path, tmp_path: Path
) -> None:
    ray = pytest.importorskip("ray")
    setup = setup_for(tmp_path, preset, data)
    lines: list[str] = []
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        activity = run_experiment(TOY, setup, lines.append, launcher=RayLauncher(cpus_per_run=1))
    finally:
        ray.shutdown()
    assert tables(setup) == local_tables
    assert [name for name, _ in activity.trained] == [
        "slhsp-seg10-ann10-s0",
        "slhsp-seg10-ann10-s1",
    ]
    assert activity.failed == [] and len(activity.evaluated) == 2
    assert sum("submitted as a Ray task" in line for line in lines) == 2
    assert not ray.is_initialized()


def test_failed_and_busy_jobs_are_reported_and_the_files_still_written(
    preset: Path, data: Path, tmp_path: Path
) -> None:
    from slhsp.training.lock import run_lock

    setup = setup_for(tmp_path, preset, data)
    held, broken = (setup.run_dir(RunSpec("slhsp", 10, 10, seed)) for seed in (0, 1))
    broken.mkdir(parents=True)
    (broken / "config.yaml").write_text("seed: [unclosed\n")  # the job fails reading it
    launcher = SubmititLauncher(tmp_path / "jobs", cluster="local", minutes=10, poll_seconds=0.2)
    lines: list[str] = []
    with run_lock(held):  # as another sweep, on another machine, would hold it
        activity = run_experiment(TOY, setup, lines.append, launcher=launcher)
    assert activity.busy == [held.name]
    [(run, error)] = activity.failed
    assert run == broken.name and error.startswith("ConfigError: ") and "log " in error
    assert "config.yaml: not valid YAML" in error
    assert any(f"{broken.name}: FAILED" in line for line in lines)
    assert [p.name for p in activity.outputs][:2] == list(TABLES)


def test_the_command_exits_non_zero_naming_the_failed_run(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    def failed(*args: object, **kwargs: object) -> sweep.Activity:
        return sweep.Activity(failed=[("slhsp-seg10-ann10-s1", "RunError: no train episodes")])

    monkeypatch.setattr(sweep, "run_experiment", failed)
    arguments = ["experiment", "table4", "--env", "babyai", "--preset", "tiny", "--launcher"]
    result = CliRunner().invoke(app, [*arguments, "ray", "--out", str(tmp_path)])
    assert result.exit_code == 1, result.output
    assert "run slhsp-seg10-ann10-s1 failed: RunError: no train episodes" in result.output


@pytest.mark.parametrize("launcher, extra", [("ray", "ray"), ("slurm", "slurm")])
def test_a_missing_extra_names_the_pip_command(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, launcher: str, extra: str
) -> None:
    monkeypatch.setitem(sys.modules, "ray" if launcher == "ray" else "submitit", None)
    arguments = ["experiment", "table4", "--env", "babyai", "--preset", "tiny"]
    result = CliRunner().invoke(app, [*arguments, "--out", str(tmp_path), "--launcher", launcher])
    assert result.exit_code == 2, result.output
    assert f"pip install 'slhsp[{extra}]'" in result.output
    assert not (tmp_path / "babyai-tiny").exists()  # it failed before any work


def test_slurm_needs_sbatch(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(LauncherError, match="no sbatch"):
        SubmititLauncher(tmp_path).check()


@pytest.mark.parametrize(
    "more, message",
    [
        (["--ray-address", "auto"], "--ray-address: not an option of --launcher local"),
        (["--launcher", "ray", "--slurm-time", "5"], "--slurm-time: not an option of --launcher"),
        (["--launcher", "slurm", "--slurm-option", "account"], "write key=value"),
        (["--launcher", "dask"], "choose from local, ray, slurm"),
    ],
)
def test_launcher_options_are_checked(more: list[str], message: str, tmp_path: Path) -> None:
    arguments = ["experiment", "table4", "--env", "babyai", "--preset", "tiny", "--dry-run"]
    result = CliRunner().invoke(app, [*arguments, "--out", str(tmp_path), *more])
    assert result.exit_code == 2, result.output
    assert message in result.output


def test_the_dry_run_says_where_the_runs_would_go(tmp_path: Path) -> None:
    arguments = ["experiment", "table4", "--env", "babyai", "--preset", "tiny", "--dry-run"]
    more = ["--launcher", "slurm", "--slurm-partition", "gpu", "--cpus-per-run", "4"]
    result = CliRunner().invoke(app, [*arguments, "--out", str(tmp_path), *more])
    assert result.exit_code == 0, result.output
    assert "launcher slurm: one SLURM job per run on partition gpu, 4 CPU(s)" in result.output
    assert str(tmp_path / "babyai-tiny" / "table4" / "slurm") in result.output


def test_a_job_pickles_with_absolute_folders(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.chdir(tmp_path)
    setup = Setup(env="babyai", preset="tiny", seeds=2, out=Path("results"), workers=4,
                  data_settings=SMALL.settings())  # fmt: skip
    [first, _] = run_jobs(TOY, setup)
    sent = portable(first, workers=1)
    back = pickle.loads(pickle.dumps(sent))
    assert back == sent and back.setup.workers == 1
    assert back.setup.run_dir(back.run) == (tmp_path / setup.run_dir(first.run)).resolve()
    assert back.setup.stores() == setup.stores()
    assert back.prefix == "[run 1/2] slhsp-seg10-ann10-s0"


@pytest.mark.parametrize("level, shown", [(logging.INFO, True), (logging.WARNING, False)])
def test_a_worker_logs_at_the_verbosity_of_the_command(
    level: int, shown: bool, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    setup = Setup(env="babyai", preset="tiny", seeds=1, data_settings=SMALL.settings())
    [job] = run_jobs(TOY, setup)
    logger = logging.getLogger("slhsp")
    monkeypatch.setattr(logger, "level", level)
    sent = portable(job, workers=1)
    assert sent.log_level == level  # -q travels with the job

    def fake_run_job(job: sweep.RunJob, log: Log) -> sweep.Activity:
        log(f"{job.prefix}: training")
        logger.warning("a warning")
        return sweep.Activity()

    monkeypatch.setattr(launchers, "run_job", fake_run_job)
    monkeypatch.setattr(logger, "handlers", [])  # a fresh worker process
    monkeypatch.setattr(logger, "level", logging.NOTSET)
    launchers.execute_job(sent)
    err = capsys.readouterr().err
    assert "a warning" in err
    assert ("slhsp-seg10-ann10-s0: training" in err) is shown


def test_the_error_line_of_a_submitit_trace() -> None:
    text = (
        "Job (task=0) failed during processing with trace:\n----------------------\n"
        'Traceback (most recent call last):\n  File "x.py", line 1, in <module>\n'
        "slhsp.experiments.launchers.JobFailed: RunError: no train episodes\n"
        "----------------------\nYou can check full logs with 'job.stderr(0)'\n"
    )
    assert trace_line(text) == "RunError: no train episodes"
    assert trace_line("Job 7 has not produced any output (state: TIMEOUT)\n") == (
        "Job 7 has not produced any output (state: TIMEOUT)"
    )


class FakeJob:
    """A submitted job of :class:`FakeSubmitit`: never ends by itself, records its cancel."""

    def __init__(self, number: int) -> None:
        self.job_id = str(number)
        self.paths = SimpleNamespace(stderr=Path(f"{number}_0_log.err"))
        self.cancelled = False

    def done(self) -> bool:
        return self.cancelled

    def cancel(self, check: bool = True) -> None:
        self.cancelled = True


def fake_submitit(submitted: list[FakeJob], fail_at: int | None) -> SimpleNamespace:
    """A stand-in for submitit whose ``fail_at``-th submission fails, and whose wait is a
    Ctrl-C."""

    class Executor:
        def __init__(self, folder: Path, cluster: str | None) -> None:
            pass

        def update_parameters(self, **parameters: object) -> None:
            pass

        def submit(self, function: object, job: object) -> FakeJob:
            if len(submitted) == fail_at:
                raise RuntimeError("sbatch: error: invalid partition specified: nope")
            submitted.append(FakeJob(100 + len(submitted)))
            return submitted[-1]

    def interrupted(handles: object, poll_frequency: float) -> Iterator[FakeJob]:
        raise KeyboardInterrupt
        yield  # a generator, as submitit's

    return SimpleNamespace(AutoExecutor=Executor, helpers=SimpleNamespace(as_completed=interrupted))


@pytest.mark.parametrize("fail_at", [1, None])
def test_a_failed_submission_or_ctrl_c_cancels_the_submitted_jobs(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, fail_at: int | None
) -> None:
    submitted: list[FakeJob] = []
    monkeypatch.setitem(sys.modules, "submitit", fake_submitit(submitted, fail_at))
    jobs = run_jobs(TOY, setup_for(tmp_path, Path("tiny.yaml"), tmp_path / "data"))
    launcher = SubmititLauncher(tmp_path / "jobs", cluster="local")
    lines: list[str] = []
    with pytest.raises(KeyboardInterrupt if fail_at is None else LauncherError) as raised:
        launcher.launch(jobs, lines.append)
    assert len(submitted) == (2 if fail_at is None else 1)
    assert all(job.cancelled for job in submitted)
    assert lines[-1] == f"slurm: stopped, {len(submitted)} job(s) cancelled"
    if fail_at is not None:
        assert "[run 2/2] slhsp-seg10-ann10-s1: not submitted: sbatch: error" in str(raised.value)
