"""Training smoke, report smoke, and the shipped policy reproducing its report."""

from __future__ import annotations

import argparse
import json
import types
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baselines.evaluate import (
    EnsemblePolicy,
    EpisodeMetrics,
    LearnedPolicy,
    bootstrap_ci,
    load_policy,
    run_scenarios,
)
from baselines.report import (
    HELD_OUT_SEED,
    PER_WING_LQI,
    ReportConfig,
    _flight,
    _headline,
    _markdown,
    write_report,
)
from flapmav_env.errors import InvalidConfigError
from flapmav_env.randomization import Randomization
from train.run import (
    TrainConfig,
    ensemble_members,
    eval_columns,
    new_crashes,
    resume_seed,
    run_config_path,
    selection_score,
    train,
)

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "models" / "residual_ppo_hover"
SHIPPED_REPORT = ROOT / "report" / "results.json"


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cfg = TrainConfig(
        task="hover",
        num_envs=8,
        total_timesteps=2048,
        n_steps=128,
        batch_size=512,
        n_epochs=1,
        eval_every_steps=1024,
        eval_episodes=4,
        eval_duration_s=0.5,
        mission_eval_episodes=2,
        mission_eval_duration_s=0.5,
        checkpoint_every_steps=1024,
        ensemble_steps=(1024, 2048),
    )
    return train(cfg, tmp_path_factory.mktemp("run"), progress=False)


def test_training_smoke_writes_a_complete_run(smoke_run: Path) -> None:
    for name in (
        "config.json",
        "model.zip",
        "obs_norm.npz",
        "eval.csv",
        "best/model.zip",
        "best/config.json",
    ):
        assert (smoke_run / name).exists(), name
    assert any((smoke_run / "checkpoints").glob("step_*.zip"))
    assert any((smoke_run / "tb").rglob("events*"))
    cfg = json.loads((smoke_run / "config.json").read_text())
    assert cfg["algo"] == "ppo" and cfg["total_timesteps"] == 2048
    rows = (smoke_run / "eval.csv").read_text().splitlines()
    assert rows[1].startswith("0,")  # the untrained residual is evaluated too
    # The untrained residual head is zero: exactly the thesis controller (on both
    # validation tasks: hover RMS and crash rate, mission crash rate).
    assert rows[0].endswith(",mission_crash_rate,lqi_mission_crash_rate")
    first = [float(v) for v in rows[1].split(",")]
    assert first[2] == first[4] and first[3] == first[5] and first[6] == first[7]


def test_checkpoint_ensemble_is_the_mean_of_its_members(smoke_run: Path) -> None:
    ens_dir = smoke_run / "ensemble"
    spec = json.loads((ens_dir / "ensemble.json").read_text())
    assert spec["members"] == ["step_1024", "step_2048"]
    ens = load_policy(ens_dir)
    assert isinstance(ens, EnsemblePolicy) and ens.control == "residual"
    members = [LearnedPolicy.load(ens_dir / m) for m in spec["members"]]
    for m in members:
        _assert_act_is_predict(m)  # PPO with gSDE
    # Each member is its checkpoint with that checkpoint's observation statistics.
    assert not np.array_equal(members[0].obs_mean, members[1].obs_mean)
    obs = np.random.default_rng(1).standard_normal((6, 35)).astype(np.float32) * 0.1
    want = np.mean([m.act(obs) for m in members], axis=0, dtype=np.float64).astype(np.float32)
    np.testing.assert_array_equal(ens.act(obs), want)
    assert not np.array_equal(members[0].act(obs), members[1].act(obs))
    # Validated on the run's validation sets, with its draws lost where the LQI flies:
    # the same numbers as flying it again.
    val = json.loads((ens_dir / "validation.json").read_text())
    assert [s["seed"] for s in val["hover_sets"]] == [900_000] and val["hover_sets"][0]["draws"] == 4
    hov = run_scenarios(ens, "hover", 900_000, 4, "default", duration_s=0.5)
    lqi = run_scenarios("lqi", "hover", 900_000, 4, "default", duration_s=0.5)
    mis = run_scenarios(ens, "mission", 900_000, 2, "default", duration_s=0.5)
    mis_lqi = run_scenarios("lqi", "mission", 900_000, 2, "default", duration_s=0.5)
    assert val["hover_sets"][0]["mean_rms_position_m"] == float(hov.rms_position.mean())
    assert val["hover_sets"][0]["lqi_mean_rms_position_m"] == float(lqi.rms_position.mean())
    assert val["mission_crash_rate"] == float(mis.crashed.mean())
    assert val["new_crashes"] == new_crashes([(hov.crashed, lqi.crashed), (mis.crashed, mis_lqi.crashed)])
    # It flies through the Gymnasium API like any learned policy.
    m = run_scenarios(ens, "hover", 5, 2, "default", duration_s=0.2)
    assert m.rms_position.shape == (2,)
    single = EnsemblePolicy(ens_dir, members[:1])
    np.testing.assert_array_equal(single.act(obs), members[0].act(obs))
    with pytest.raises(ValueError, match="differ in control, residual_scale or timing"):
        EnsemblePolicy(ens_dir, [members[0], replace(members[1], residual_scale=(1.0,) * 6)])
    with pytest.raises(ValueError, match="twice"):
        EnsemblePolicy(ens_dir, [members[0], members[0]])


def test_ensemble_members_and_config() -> None:
    assert ensemble_members((1000, 2000), [512, 2048, 1024], 100) == [1024, 2048]
    assert ensemble_members((1024,), [1024, 2048], 1024) == [1024]
    with pytest.raises(InvalidConfigError, match="twice"):
        ensemble_members((1000, 1024), [1024, 2048], 100)
    with pytest.raises(InvalidConfigError, match=r"no checkpoint in \[3000, 3100\)"):
        ensemble_members((3000,), [1024, 2048], 100)
    # A checkpoint from a later stage never stands in for a missing one.
    with pytest.raises(InvalidConfigError, match=r"no checkpoint in \[2500000, 3000000\)"):
        ensemble_members((2_500_000, 7_000_000), [5_500_032, 6_000_000, 7_000_000], 500_000)
    ok = TrainConfig(total_timesteps=2_000_000, ensemble_steps=(500_000, 2_000_000))
    assert TrainConfig.from_dict(ok.to_dict()) == ok
    for bad in ((250_000,), (500_000, 500_000), (0,), 500_000, (2_500_000,)):
        with pytest.raises(InvalidConfigError, match="ensemble_steps"):
            TrainConfig(total_timesteps=2_000_000, ensemble_steps=bad)  # type: ignore[arg-type]


def test_resume_continues_from_a_checkpoint(
    smoke_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A resume trains on to the run's configured total (or `add_timesteps` more) and
    records the new total; what it refuses leaves no run behind. Its envs are seeded
    from (seed, the checkpoint's steps) above every evaluated seed range, so it replays
    neither the first run's episodes nor validation or report draws."""
    from flapmav_env import sb3

    seeds: list[int | None] = []
    real_seed = sb3.FlapMAVVecEnv.seed

    def record(self: sb3.FlapMAVVecEnv, seed: int | None = None) -> object:
        seeds.append(seed)
        return real_seed(self, seed)

    monkeypatch.setattr(sb3.FlapMAVVecEnv, "seed", record)
    ckpt = sorted((smoke_run / "checkpoints").glob("step_*.zip"))[0]
    saved = json.loads((smoke_run / "config.json").read_text())
    cfg = TrainConfig.from_dict(saved)
    # The resumed run saves only its own checkpoints (steps 1024..2048, so only 2048):
    # the 1024 + 2048 ensemble is refused before any training.
    with pytest.raises(InvalidConfigError, match=r"ensemble_steps.*must lie in \(1024, 2048\]"):
        train(cfg, tmp_path / "resumed", resume=ckpt, progress=False)
    assert not (tmp_path / "resumed" / "model.zip").exists()
    assert not (tmp_path / "resumed" / "config.json").exists()  # a refused run is no run
    cfg = TrainConfig.from_dict({**saved, "ensemble_steps": []})
    seeds.clear()
    out = train(cfg, tmp_path / "resumed2", resume=ckpt, progress=False)
    # The envs' construction, SB3's load (it seeds the env with the model's seed), then
    # last the resume's own, which the first reset of the training uses.
    assert seeds[0] == cfg.seed and seeds[-1] == resume_seed(cfg.seed, 1024), seeds
    assert 2**31 <= seeds[-1] < 2**31 + 2**30 and resume_seed(cfg.seed, 2048) != seeds[-1]
    assert (out / "model.zip").exists()
    rows = (out / "eval.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in (rows[0], rows[-1])] == [1024, 2048]
    assert json.loads((out / "config.json").read_text())["total_timesteps"] == 2048
    # From the run's last checkpoint there is nothing left to train unless asked.
    last = smoke_run / "checkpoints" / "step_2048.zip"
    with pytest.raises(InvalidConfigError, match=r"checkpoint is at 2,048 steps.*configured for 2,048"):
        train(cfg, tmp_path / "resumed3", resume=last, progress=False)
    assert not (tmp_path / "resumed3" / "config.json").exists()
    for bad in (0, -5, 1.5):
        with pytest.raises(InvalidConfigError, match="add_timesteps"):
            train(cfg, tmp_path / "r", resume=last, progress=False, add_timesteps=bad)  # type: ignore[arg-type]
    with pytest.raises(InvalidConfigError, match="only with `resume`"):
        train(cfg, tmp_path / "r", progress=False, add_timesteps=128)


def test_resume_refuses_a_different_validation(smoke_run: Path, tmp_path: Path) -> None:
    """Resuming into a run whose eval.csv has other columns would mix validations: refused."""
    import shutil

    run = tmp_path / "copy"
    shutil.copytree(smoke_run, run)
    ckpt = sorted((run / "checkpoints").glob("step_*.zip"))[0]
    cfg = TrainConfig.from_dict(
        {
            **json.loads((run / "config.json").read_text()),
            "selection": "no_new_crashes",
            "total_timesteps": 512,
            "ensemble_steps": [],
        }
    )
    with pytest.raises(InvalidConfigError, match=r"fixes selection: 'score' -> 'no_new_crashes'"):
        train(cfg, run, resume=ckpt, progress=False, add_timesteps=512)
    # Without the run's config.json the validation curve's own columns still refuse it.
    (run / "config.json").unlink()
    with pytest.raises(InvalidConfigError, match="cannot resume into"):
        train(cfg, run, resume=ckpt, progress=False, add_timesteps=512)


def test_runs_are_never_mixed(smoke_run: Path, tmp_path: Path) -> None:
    """A fresh run refuses a directory holding a run; a resume keeps the run's options,
    needs the checkpoint's normalisation statistics and logs into its own directory."""
    import shutil

    from flapmav_env import cli

    saved = json.loads((smoke_run / "config.json").read_text())
    cfg = TrainConfig.from_dict({**saved, "total_timesteps": 256, "ensemble_steps": []})
    with pytest.raises(InvalidConfigError, match=r"already holds a training run \(config\.json, eval\.csv"):
        train(cfg, smoke_run, progress=False)
    assert json.loads((smoke_run / "config.json").read_text()) == saved  # untouched
    ckpt = sorted((smoke_run / "checkpoints").glob("step_*.zip"))[0]
    with pytest.raises(InvalidConfigError, match=r"fixes n_steps: 128 -> 64"):
        train(replace(cfg, n_steps=64), tmp_path / "r1", resume=ckpt, progress=False)
    with pytest.raises(InvalidConfigError, match="no VecNormalize statistics beside it"):
        train(cfg, tmp_path / "r2", resume=smoke_run / "best" / "model.zip", progress=False)
    assert not (tmp_path / "r1").exists() and not (tmp_path / "r2").exists()
    # The CLI resumes with the run's own config when no --config is given.
    run = tmp_path / "copy"
    shutil.copytree(smoke_run, run)
    shutil.rmtree(run / "tb", ignore_errors=True)
    argv = ["train", "--resume", str(run / "checkpoints" / "step_2048.zip"), "--out", str(run)]
    assert cli.main([*argv, "--total-timesteps", "128", "--no-progress"]) == 0
    after = json.loads((run / "config.json").read_text())
    assert after == {**saved, "total_timesteps": 2048 + 128, "ensemble_steps": []}  # steps added
    assert (run / "tb").is_dir()  # not the checkpoint's old log directory
    # From another directory's checkpoint: that run's config; with none to find: exit 2.
    lone = tmp_path / "lone" / "ckpts"
    lone.mkdir(parents=True)
    for f in (ckpt, ckpt.with_name(ckpt.stem + "_vecnormalize.pkl")):
        shutil.copy(f, lone / f.name)
    with pytest.raises(SystemExit) as stop:
        cli.main(["train", "--resume", str(lone / ckpt.name), "--out", str(tmp_path / "r3")])
    assert stop.value.code == 2 and not (tmp_path / "r3").exists()
    # A run's final model.zip continues that run's config, not one lying beside the run
    # (the checkpoint's grandparent: a session-25 review found the CLI reading it).
    (tmp_path / "config.json").write_text(json.dumps({**saved, "algo": "sac"}))
    assert run_config_path(tmp_path / "new", run / "model.zip") == run / "config.json"
    assert run_config_path(tmp_path / "new", run / "checkpoints" / "step_2048.zip") == run / "config.json"
    assert run_config_path(run, lone / ckpt.name) == run / "config.json"  # --out's first
    assert run_config_path(tmp_path / "new", lone / ckpt.name) is None


def test_config_validation() -> None:
    with pytest.raises(InvalidConfigError, match="algo"):
        TrainConfig(algo="dqn")
    with pytest.raises(InvalidConfigError, match="unknown training options"):
        TrainConfig.from_dict({"learning_rat": 1e-3})
    with pytest.raises(InvalidConfigError, match="lr_schedule"):
        TrainConfig(lr_schedule="cosine")
    with pytest.raises(InvalidConfigError, match="mission_eval_episodes"):
        TrainConfig(mission_eval_episodes=-1)
    with pytest.raises(InvalidConfigError, match="mission_eval_duration_s"):
        TrainConfig(mission_eval_duration_s=0.0)
    with pytest.raises(InvalidConfigError, match="selection"):
        TrainConfig(selection="best_rms")
    for bad in (((700_000, 0),), ((700_000, True),), 700_000):
        with pytest.raises(InvalidConfigError, match="extra_eval_sets"):
            TrainConfig(extra_eval_sets=bad)  # type: ignore[arg-type]
    with pytest.raises(InvalidConfigError, match="extra_eval_sets"):
        TrainConfig.from_dict({"extra_eval_sets": [700_000, 256]})
    with pytest.raises(InvalidConfigError, match="num_envs"):
        TrainConfig(num_envs="8")  # type: ignore[arg-type]
    with pytest.raises(InvalidConfigError, match=r"mission_envs.*\[0, num_envs - 1 = 7\]"):
        TrainConfig(num_envs=8, mission_envs=8)
    # A None seed would let SB3 and torch draw from global entropy: refused.
    for bad_seed in (None, -1, 1.5, True, 2**32):
        with pytest.raises(InvalidConfigError, match=r"`seed` must be an integer in \[0, 2\*\*32 - 1\]"):
            TrainConfig.from_dict({"seed": bad_seed})
    with pytest.raises(InvalidConfigError, match="eval_seed"):
        TrainConfig(eval_seed=None)  # type: ignore[arg-type]
    bad_values = {
        "obs_mask": [(99,), (3, 3), (-1,)],
        "learning_rate": [float("nan"), -1.0, 0.0],
        "torch_threads": [0],
        "eval_every_steps": [0],
        "checkpoint_every_steps": [-1],
        "gamma": [1.5, 0.0],
        "gae_lambda": [1.1],
        "clip_range": [0.0],
        "ent_coef": [float("inf")],
        "net_arch": [(), (64, 0)],
        "residual_scale": [(1.0,) * 5, (1.0, 1.0, 1.0, 1.0, 1.0, float("nan"))],
        "extra": [[1]],
    }
    for name, values in bad_values.items():
        for v in values:
            with pytest.raises(InvalidConfigError, match=f"`{name}` must"):
                TrainConfig(**{name: v})  # type: ignore[arg-type]
    with pytest.raises(InvalidConfigError, match="`net_arch` must be a list"):
        TrainConfig.from_dict({"net_arch": 5})


def test_selection_rules_on_synthetic_validations() -> None:
    """The two rules on hand-made validations: "score" adds hover RMS, hover crash rate
    and mission crash rate; "no_new_crashes" disqualifies any validation that loses a
    draw the LQI flies (on any set, missions included), then ranks by the mean RMS."""
    lqi = np.array([False, True, False, False])
    assert new_crashes([(np.array([False, True, True, False]), lqi)]) == 1
    assert new_crashes([(np.array([False, False, False, False]), lqi), (lqi, lqi)]) == 0
    assert new_crashes([(lqi, lqi), (np.array([True, True]), np.array([False, True]))]) == 1
    row = {"mean_rms_position_m": 0.004, "crash_rate": 0.02, "mission_crash_rate": 0.1}
    assert selection_score(TrainConfig(), row) == pytest.approx(0.124, rel=1e-12)
    hover_only = {k: row[k] for k in ("mean_rms_position_m", "crash_rate")}
    assert selection_score(TrainConfig(), hover_only) == pytest.approx(0.024, rel=1e-12)
    rule = TrainConfig(selection="no_new_crashes", extra_eval_sets=((700_000, 8),))
    good = {**row, "mean_rms_all_sets_m": 0.0042, "eligible": 1.0}
    assert selection_score(rule, good) == 0.0042
    assert selection_score(rule, {**good, "eligible": 0.0}) == np.inf
    tail = ["rms_700000_m", "crash_rate_700000", "new_crashes", "mean_rms_all_sets_m", "eligible"]
    assert eval_columns(rule)[-5:] == tail
    assert eval_columns(TrainConfig(mission_eval_episodes=0)) == [
        "timesteps",
        "wall_s",
        "mean_rms_position_m",
        "crash_rate",
        "lqi_mean_rms_position_m",
        "lqi_crash_rate",
    ]


def test_no_new_crashes_selection(tmp_path: Path) -> None:
    """The "no_new_crashes" rule: every evaluation counts the validation draws (hover
    sets and missions) lost where LQI flies; the untrained residual (= LQI) has none and
    qualifies, so a kept model always exists."""
    cfg = TrainConfig(
        task="hover",
        num_envs=4,
        total_timesteps=512,
        n_steps=64,
        batch_size=256,
        n_epochs=1,
        eval_every_steps=256,
        eval_episodes=2,
        eval_duration_s=0.3,
        mission_eval_episodes=1,
        mission_eval_duration_s=0.3,
        extra_eval_sets=((700_000, 3),),
        selection="no_new_crashes",
        checkpoint_every_steps=10**9,
    )
    run = train(cfg, tmp_path / "run", progress=False)
    rows = [r.split(",") for r in (run / "eval.csv").read_text().splitlines()]
    assert rows[0][-5:] == [
        "rms_700000_m",
        "crash_rate_700000",
        "new_crashes",
        "mean_rms_all_sets_m",
        "eligible",
    ]
    first = dict(zip(rows[0], rows[1], strict=True))
    assert first["new_crashes"] == "0" and first["eligible"] == "1"
    rms = [float(first["mean_rms_position_m"]), float(first["rms_700000_m"])]
    assert float(first["mean_rms_all_sets_m"]) == pytest.approx(np.mean(rms), rel=1e-12)
    assert (run / "best" / "model.zip").exists()
    saved = TrainConfig.from_dict(json.loads((run / "config.json").read_text()))
    assert saved.extra_eval_sets == ((700_000, 3),) and saved.selection == "no_new_crashes"


def test_concat_vec_env_equals_its_parts() -> None:
    """Hover and Mission envs trained side by side (``mission_envs``) step exactly as
    they would apart, each with its own seed."""
    from flapmav_env.sb3 import ConcatVecEnv, FlapMAVVecEnv

    both = ConcatVecEnv([FlapMAVVecEnv(3, task="hover"), FlapMAVVecEnv(2, task="mission")])
    assert list(both.seed(5)) == [5, 6, 7, 8, 9]
    # Env j of the whole gets seed + j across 2**32 too, as in one VecEnv (a review found the
    # second part's base wrapped while the first part's envs did not).
    assert list(both.seed(2**32 - 2)) == [2**32 - 2 + j for j in range(5)]
    both.seed(5)
    parts = [FlapMAVVecEnv(3, task="hover", seed=5), FlapMAVVecEnv(2, task="mission", seed=8)]
    assert both.num_envs == 5
    np.testing.assert_array_equal(both.reset(), np.concatenate([p.reset() for p in parts]))
    rng = np.random.default_rng(0)
    for _ in range(4):
        a = rng.uniform(-0.5, 0.5, (5, 6)).astype(np.float32)
        both.step_async(a)
        obs, rew, done, infos = both.step_wait()
        parts[0].step_async(a[:3])
        parts[1].step_async(a[3:])
        split = [p.step_wait() for p in parts]
        np.testing.assert_array_equal(obs, np.concatenate([s[0] for s in split]))
        np.testing.assert_array_equal(rew, np.concatenate([s[1] for s in split]))
        np.testing.assert_array_equal(done, np.concatenate([s[2] for s in split]))
        assert len(infos) == 5
    assert both.get_attr("task", [0, 4]) == [parts[0].driver.task, parts[1].driver.task]


def test_report_smoke(smoke_run: Path, tmp_path: Path) -> None:
    paths = write_report(smoke_run / "best", tmp_path, ReportConfig(held_out_draws=3, quick=True))
    md = (tmp_path / "report.md").read_text()
    assert "## (a) Held-out uncertainty draws" in md and "## (e) Patch width" in md
    assert "| policy | max x (mm) | max y (mm) | max z (mm) | max φ (mrad) | effort | saturated (%) |" in md
    html = (tmp_path / "report.html").read_text()
    assert html.startswith("<!doctype html>") and "data:image/png;base64," in html
    res = json.loads((tmp_path / "results.json").read_text())
    assert (
        res["held_out"]["seed"] == HELD_OUT_SEED and len(res["held_out"]["per_draw"]["LQI"]["crashed"]) == 3
    )
    assert all(p.exists() for p in paths)
    # Same command, same numbers.
    write_report(smoke_run / "best", tmp_path / "again", ReportConfig(held_out_draws=3, quick=True))
    assert (tmp_path / "again" / "results.json").read_text() == (tmp_path / "results.json").read_text()
    # An ensemble reports like a single policy and says what it is.
    write_report(smoke_run / "ensemble", tmp_path / "ens", ReportConfig(held_out_draws=2, quick=True))
    md = (tmp_path / "ens" / "report.md").read_text()
    assert "checkpoints at 1,024, 2,048 steps (a checkpoint ensemble)" in md
    # A quick run says so; lost flights' RMS says what it covers.
    assert "**A `--quick` smoke run, not a result**: held-out episodes 1.0 s, mission 2.0 s" in md
    # (A quick run's 2-s thesis flights end before the ~21.6-s loss, so a loss is
    # written into its results to check the row's wording.)
    case, by = next(iter(res["thesis_cases"].items()))
    name = next(iter(by))
    by[name]["lost_at_s"] = 1.25
    lost = [ln for ln in _markdown(res, {}).splitlines() if "**lost at" in ln and ln.startswith("| ")]
    assert len(lost) == 1 and lost[0].startswith(f"| {case} | {name} | **lost at 1.25 s** |")
    assert lost[0].count(" until lost |") == 2


def test_report_refuses_bad_policies_and_counts(smoke_run: Path, tmp_path: Path) -> None:
    for bad in (0, 100_001):
        with pytest.raises(
            InvalidConfigError, match=r"`held_out_draws` \(--draws\) must be an integer in \[1, 100000\]"
        ):
            ReportConfig(held_out_draws=bad)
    with pytest.raises(InvalidConfigError, match="`mission_draws`"):
        ReportConfig(mission_draws=True)
    with pytest.raises(InvalidConfigError, match=r"no config\.json"):
        write_report(tmp_path, tmp_path / "r", ReportConfig(quick=True))
    import shutil

    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text("{not json")
    with pytest.raises(InvalidConfigError, match="not readable JSON"):
        write_report(broken, tmp_path / "r", ReportConfig(quick=True))
    shutil.copy(smoke_run / "config.json", broken / "config.json")
    with pytest.raises(InvalidConfigError, match=r"holds no policy \(model\.zip"):
        write_report(broken, tmp_path / "r", ReportConfig(quick=True))
    afile = tmp_path / "afile"
    afile.write_text("")
    with pytest.raises(InvalidConfigError, match="exists and is not a directory"):
        write_report(smoke_run / "best", afile, ReportConfig(quick=True))
    assert not (tmp_path / "r").exists()
    # The columns are named by control mode: a residual run is not a direct policy.
    with pytest.raises(InvalidConfigError, match="must be a control='direct' policy"):
        write_report(
            smoke_run / "best", tmp_path / "r", ReportConfig(quick=True), direct_policy=smoke_run / "best"
        )


def test_headline_with_no_common_survivor() -> None:
    p = {
        "both_survive": 0,
        "rms_position_reduction": 0.1,
        "learned_crashes_where_lqi_survives": 0,
        "lqi_crashes_where_learned_survives": 0,
    }
    s = {"episodes": 2, "mean_rms_position_m": 0.01, "crash_rate": 1.0}
    res = {
        "held_out": {
            "summary": {"LQI": s, "LQI + residual": s},
            "paired_with_lqi": {"LQI + residual": p},
            "task": "hover",
            "seed": 1,
        },
        "thesis_cases": {
            "nominal": {
                "LQI": {"mean_rms_position_m": 0.01, "lost_at_s": None},
                "LQI + residual": {"mean_rms_position_m": 0.01, "lost_at_s": None},
            }
        },
    }
    lines = _headline(res)
    assert "- No draw survives under both policies." in lines and not any("nan" in ln for ln in lines)


def test_headline_says_when_a_flight_was_lost() -> None:
    # A lost flight's RMS covers only the flown part; the headline must not pass it off as a full mission.
    assert _flight({"mean_rms_position_m": 0.01134, "lost_at_s": None}) == "11.34 mm"
    lost = _flight({"mean_rms_position_m": 0.00224, "lost_at_s": 41.9066})
    assert lost == "**lost at 41.91 s** (2.24 mm until then)"


def test_bootstrap_is_seeded() -> None:
    x = np.arange(10.0)
    assert bootstrap_ci(x, 3) == bootstrap_ci(x, 3)
    lo, hi = bootstrap_ci(x, 3)
    assert lo < 4.5 < hi


@pytest.mark.skipif(not SHIPPED.exists() or not SHIPPED_REPORT.exists(), reason="no shipped policy")
def test_shipped_policy_reproduces_report_headline_on_a_few_draws() -> None:
    res = json.loads(SHIPPED_REPORT.read_text())
    held = res["held_out"]
    k = 4
    policy = load_policy(SHIPPED)
    lqi = run_scenarios("lqi", held["task"], held["seed"], k, "default")
    learned = run_scenarios(policy, held["task"], held["seed"], k, "default")
    # The vector env seeds env i with seed + i, so the first k draws of the report's
    # 200 are these k. The LQI (all Rust) must match bit for bit on any x86-64 CPU. The
    # learned policy's actions are the same bits in a batch of any size (baselines/actor.py),
    # so on the CPU and NumPy build that wrote the report it matches bit for bit too; on
    # others NumPy's BLAS kernels may round its float64 products differently (1e-16),
    # which these benign draws keep far below the 1e-6 here (well below any printed figure).
    want_lqi = np.array(held["per_draw"]["LQI"]["rms_position"][:k])
    want_learned = np.array(held["per_draw"]["LQI + residual"]["rms_position"][:k])
    np.testing.assert_array_equal(lqi.rms_position, want_lqi)
    np.testing.assert_allclose(learned.rms_position, want_learned, rtol=1e-6, atol=0)
    assert lqi.crashed.tolist() == held["per_draw"]["LQI"]["crashed"][:k]
    assert learned.crashed.tolist() == held["per_draw"]["LQI + residual"]["crashed"][:k]
    # Draws 0-3 crash under neither policy: also fly draws behind the crash claims, each
    # alone at its own seed (a draw flies the same bits in a batch of any size; see
    # test_a_learned_policy_flies_each_draw_the_same_whatever_the_number_of_envs).
    _assert_draws_reproduce(policy, held, {13: (True, False), 16: (True, False), 18: (True, True)})


def _assert_draws_reproduce(
    policy: LearnedPolicy | EnsemblePolicy, held: dict, draws: dict[int, tuple[bool, bool]]
) -> None:
    """Each draw i (LQI crashed?, residual crashed?) as results.json says, flown with n = 1 at
    seed + i: crash flag, crash time and RMS position as the first draws are compared."""
    for i, roles in draws.items():
        flown: tuple[tuple[str, str | LearnedPolicy | EnsemblePolicy, bool], ...] = (
            ("LQI", "lqi", roles[0]),
            ("LQI + residual", policy, roles[1]),
        )
        for name, pol, crashed in flown:
            want = held["per_draw"][name]
            assert want["crashed"][i] is crashed, (i, name, "results.json no longer says this")
            m = run_scenarios(pol, held["task"], held["seed"] + i, 1, held["randomize"])
            assert m.crashed.tolist() == [crashed], (i, name)
            t_want = np.nan if want["crash_time_s"][i] is None else want["crash_time_s"][i]
            if name == "LQI":  # all Rust: bit for bit
                np.testing.assert_array_equal(m.crash_time_s, [t_want], err_msg=f"draw {i} {name}")
                np.testing.assert_array_equal(m.rms_position, [want["rms_position"][i]], err_msg=f"draw {i}")
            else:
                np.testing.assert_allclose(m.crash_time_s, [t_want], rtol=1e-6, atol=0, err_msg=f"draw {i}")
                np.testing.assert_allclose(
                    m.rms_position, [want["rms_position"][i]], rtol=1e-6, atol=0, err_msg=f"draw {i}"
                )


@pytest.mark.skipif(not SHIPPED.exists(), reason="no shipped policy")
def test_a_learned_policy_flies_each_draw_the_same_whatever_the_number_of_envs() -> None:
    """Session 22's finding: with torch's float32 batches, draw 0 of a scenario set flew
    differently alone (N=1) than among 3 or 200 envs. Now its metrics are the same bits."""
    pol = load_policy(SHIPPED)
    runs = [run_scenarios(pol, "hover", 30_000_000, n, "default", duration_s=1.0) for n in (1, 3)]
    for field in ("rms_error", "max_error", "rms_position", "effort", "crashed"):
        a, b = (np.asarray(getattr(r, field)) for r in runs)
        np.testing.assert_array_equal(a[:1], b[:1], err_msg=field)


@pytest.mark.parametrize("extra", [{}, {"use_sde": True}], ids=["plain", "gsde"])
def test_sac_smoke(tmp_path: Path, extra: dict[str, object]) -> None:
    # (With gSDE, SAC's mean head is a Sequential; the residual's zero init must find its Linear.)
    cfg = TrainConfig(
        extra=extra,
        algo="sac",
        task="hover",
        num_envs=4,
        total_timesteps=600,
        batch_size=64,
        eval_every_steps=10_000,
        eval_episodes=2,
        eval_duration_s=0.2,
        normalize_reward=False,
    )
    out = train(cfg, tmp_path / "sac", progress=False)
    pol = LearnedPolicy.load(out / "best")
    m = run_scenarios(pol, "hover", 5, 2, "default", duration_s=0.2)
    assert m.rms_position.shape == (2,)
    _assert_act_is_predict(pol)


def _assert_act_is_predict(pol: LearnedPolicy) -> None:
    """`act` is SB3's deterministic `predict` on the normalised observation (torch's
    float32 to its rounding), and each row's action is the same bits whatever the batch."""
    obs = np.random.default_rng(7).standard_normal((9, 35)).astype(np.float32)
    want, _ = pol.model.predict(pol.normalize(obs).astype(np.float32), deterministic=True)
    got = pol.act(obs)
    assert got.dtype == np.float32 and got.shape == (9, 6)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6 * float(np.abs(want).max()))
    assert pol.act(obs[0]).shape == (6,)
    for i in range(len(obs)):  # one row, a slice, or the whole batch: the same action
        np.testing.assert_array_equal(pol.act(obs[i]), got[i])
        np.testing.assert_array_equal(pol.act(obs[i:]), got[i:])


def test_gsde_and_observation_mask(tmp_path: Path) -> None:
    mask = (20, 23, 24, 25)
    cfg = TrainConfig(
        task="hover",
        num_envs=4,
        total_timesteps=512,
        n_steps=128,
        batch_size=256,
        n_epochs=1,
        eval_every_steps=10_000,
        eval_episodes=2,
        eval_duration_s=0.2,
        obs_mask=mask,
        lr_schedule="linear",
        extra={"use_sde": True, "sde_sample_freq": 8},
        reward={"effort_weight": 0.05},
    )
    out = train(cfg, tmp_path / "masked", progress=False)
    saved = json.loads((out / "config.json").read_text())
    assert saved["obs_mask"] == list(mask) and saved["extra"]["use_sde"] is True
    pol = LearnedPolicy.load(out)
    assert pol.obs_mask == mask and pol.model.use_sde
    # The policy never sees the masked components: changing them changes nothing.
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((5, 35)).astype(np.float32)
    other = obs.copy()
    other[:, list(mask)] += 3.0
    np.testing.assert_array_equal(pol.act(obs), pol.act(other))
    # Resuming continues the step counters: the first eval row is at the checkpoint's step.
    # Its first validation uses the checkpoint's statistics as saved (SB3's reset at the
    # start of learning would fold one more batch into them): the same row, bit for bit.
    ckpt = out / "model.zip"
    again = TrainConfig.from_dict(saved)
    resumed = train(again, tmp_path / "resumed", resume=ckpt, progress=False, add_timesteps=256)
    rows = (resumed / "eval.csv").read_text().splitlines()[1:]
    last = (out / "eval.csv").read_text().splitlines()[-1].split(",")
    first = rows[0].split(",")
    assert int(first[0]) == int(last[0]) >= 512
    assert first[2:] == last[2:]  # (all but the wall time)


def test_heading_config_is_the_shipped_one_with_a_heavier_heading_reward() -> None:
    """docs/envs.md (session 28) compares the shipped run with this config's: they differ in
    the reward's heading term only."""
    shipped = json.loads((ROOT / "train" / "configs_residual_ppo_hover.json").read_text())
    heading = json.loads((ROOT / "train" / "configs_residual_ppo_hover_heading.json").read_text())
    assert heading.pop("reward") == {
        "position_scale_m": 0.005,
        "heading_weight": 0.5,
        "heading_scale_rad": 0.02,
    }
    assert shipped.pop("reward") == {"position_scale_m": 0.005}
    assert heading == shipped
    TrainConfig.from_dict({**heading, "reward": {"heading_weight": 0.5, "heading_scale_rad": 0.02}})


def test_cli_finds_shipped_configs_and_names_the_training_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib.util

    from flapmav_env import cli

    monkeypatch.chdir(tmp_path)  # not the repository
    assert cli._config_path("configs_residual_ppo_hover.json").is_file()
    assert cli._config_path("train/configs_residual_ppo_hover.json").name == "configs_residual_ppo_hover.json"
    with pytest.raises(InvalidConfigError, match=r"shipped configs: configs_direct_ppo_hover\.json"):
        cli._config_path("nope.json")
    with pytest.raises(InvalidConfigError, match="not found"):  # a real path that is wrong
        cli._config_path("/nonexistent/dir/configs_residual_ppo_hover.json")
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda m: None if m == "torch" else real(m))
    with pytest.raises(
        InvalidConfigError, match=r"needs torch: pip install '\.\[train\]' in the source tree"
    ):
        cli._need_training_extra("train")


def test_cli_smoke_test_of_a_shipped_config_needs_its_own_ensemble(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A shipped config with a short budget keeps ensemble steps beyond it: refused before
    anything is written (a retry must not find a "run" there), with the option that helps."""
    from flapmav_env import cli

    out = tmp_path / "smoke"
    argv = ["train", "--config", "configs_residual_ppo_hover.json", "--total-timesteps", "16384"]
    with pytest.raises(SystemExit) as stop:
        cli.main([*argv, "--out", str(out)])
    assert stop.value.code == 2 and not (out / "config.json").exists()
    assert "--ensemble-steps none" in capsys.readouterr().err
    assert cli._ensemble_steps("none") == [] and cli._ensemble_steps("1024,2048") == [1024, 2048]
    with pytest.raises(argparse.ArgumentTypeError, match="comma-separated"):
        cli._ensemble_steps("1e6")


def test_a_ppo_batch_larger_than_its_rollout_is_refused_with_the_fix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """SB3 only warns (and trains on each whole rollout as one truncated mini-batch)
    when fewer envs make a rollout smaller than the mini-batch, e.g. `--num-envs 4`
    with a shipped config; the config names the sizes and the option that fixes it."""
    from flapmav_env import cli

    with pytest.raises(InvalidConfigError, match=r"`batch_size` = 8192 exceeds one PPO rollout, n_steps"):
        train(TrainConfig(num_envs=4, n_steps=512, batch_size=8192), tmp_path / "big", progress=False)
    assert not (tmp_path / "big").exists()
    TrainConfig(num_envs=4, n_steps=512, batch_size=2048).check_rollout()  # one whole rollout is fine
    TrainConfig(algo="sac", num_envs=4, n_steps=512, batch_size=8192).check_rollout()  # (no rollouts)
    # (A resume keeps its run's fixed sizes: a run made before the check may resume.)
    out = tmp_path / "small"
    argv = ["train", "--config", "configs_residual_ppo_hover.json", "--num-envs", "4", "--out", str(out)]
    with pytest.raises(SystemExit) as stop:
        cli.main(argv)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and not out.exists()
    assert "512 × 4 = 2048: set batch_size to at most 2048" in err and "`--batch-size`" in err
    # The CLI's --n-steps and --batch-size reach the config given to train().
    import train.run as train_run

    class Accepted(Exception):
        pass

    def accept(cfg: TrainConfig, *args: object, **kwargs: object) -> None:
        assert (cfg.num_envs, cfg.n_steps, cfg.batch_size) == (4, 64, 256)
        raise Accepted

    monkeypatch.setattr(train_run, "train", accept)
    with pytest.raises(Accepted):
        cli.main([*argv, "--n-steps", "64", "--batch-size", "256"])


def test_bootstrap_ci_is_the_95_percent_percentile_interval_of_the_mean() -> None:
    x = np.arange(10.0)
    means = x[np.random.default_rng(3).integers(0, 10, (2000, 10))].mean(axis=1)
    assert bootstrap_ci(x, 3) == tuple(np.quantile(means, [0.025, 0.975]))
    lo, hi = bootstrap_ci(x, 3)  # normal approximation: 4.5 +- 1.96 * 2.87 / sqrt(10)
    assert lo == pytest.approx(4.5 - 1.78, abs=0.15) and hi == pytest.approx(4.5 + 1.78, abs=0.15)


def test_report_statistics_on_synthetic_episodes() -> None:
    from baselines.evaluate import EpisodeMetrics
    from baselines.report import _change, _paired, _summary

    def metrics(rms_mm: list[float], crashed: list[bool]) -> EpisodeMetrics:
        n = len(rms_mm)
        return EpisodeMetrics(
            rms_error=np.zeros((n, 4)),
            max_error=np.zeros((n, 4)),
            rms_position=np.array(rms_mm) * 1e-3,
            crashed=np.array(crashed),
            crash_time_s=np.full(n, np.nan),
            effort=np.zeros(n),
            saturation_fraction=np.zeros(n),
            duration_s=np.ones(n),
        )

    learned = metrics([1, 2, 3, 10], [True, False, False, False])
    lqi = metrics([2, 2, 4, 4], [False, True, False, False])
    s = _summary(learned, 0)
    assert s["mean_rms_position_m"] == pytest.approx(0.004, rel=1e-12) and s["crash_rate"] == 0.25
    p = _paired(learned, lqi, 0)
    assert p["rms_position_reduction"] == pytest.approx(1 - 4 / 3, rel=1e-12)
    assert p["both_survive"] == 2  # draws 2 and 3
    assert p["rms_position_reduction_both_survive"] == pytest.approx(1 - 6.5 / 4, rel=1e-12)
    assert p["learned_crashes_where_lqi_survives"] == 1 and p["lqi_crashes_where_learned_survives"] == 1
    assert p["mean_rms_position_difference_m"] == pytest.approx(0.001, rel=1e-12)
    assert _change(-0.045) == "4.5 % higher" and _change(0.123) == "12.3 % lower"


@pytest.mark.skipif(not SHIPPED_REPORT.exists(), reason="no shipped report")
def test_headline_numbers_are_the_per_draw_means_of_the_shipped_report() -> None:
    from baselines.report import headline_numbers

    res = json.loads(SHIPPED_REPORT.read_text())
    h = headline_numbers(res)
    per_draw = res["held_out"]["per_draw"]
    for name, key in (("LQI", "lqi"), ("LQI + residual", "learned")):
        assert h[f"{key}_crash_rate"] == pytest.approx(np.mean(per_draw[name]["crashed"]), abs=1e-12)
        assert h[f"{key}_rms_position_m"] == pytest.approx(np.mean(per_draw[name]["rms_position"]), rel=1e-12)
    assert (h["lqi_crash_rate"], h["learned_crash_rate"]) == (0.155, 0.065)


def test_ensemble_members_window_is_half_open() -> None:
    with pytest.raises(InvalidConfigError, match=r"no checkpoint in \[1000, 1100\)"):
        ensemble_members((1000,), [1100], 100)
    assert ensemble_members((1000,), [1099], 100) == [1099]


class _ScriptedVectorEnv:
    """Stands in for FlapMAVVectorEnv in `run_scenarios`: 2 envs, scripted errors,
    inputs and ends (env 0 reaches its time limit at step 3, env 1 crashes at step 2)."""

    TRIM = np.array([0.0, 0.0, 0.5, 0.5, 0.5, 0.5])
    ERRORS = (  # (env 0, env 1) per step: env 0's errors are all negative
        (-np.array([1.0, 2.0, 3.0, 4.0]) * 1e-2, np.array([1.0, -5.0, 0.0, 3.0]) * 1e-2),
        (-np.array([3.0, 1.0, 2.0, 1.0]) * 1e-2, np.array([-2.0, 1.0, 0.0, -1.0]) * 1e-2),
        (-np.array([2.0, 2.0, 2.0, 2.0]) * 1e-2, np.full(4, 9.0)),  # env 1 is done by then
    )
    INPUTS = (  # env 0's |input - trim| per step: means 0.1, 0.02, 0.03
        np.array([0.6, 0, 0, 0, 0, 0]),
        np.array([0, 0, -0.12, 0, 0, 0]),
        np.full(6, 0.03),
    )

    def __init__(self, num_envs: int, **kwargs: object) -> None:
        assert num_envs == 2
        self.k = 0

    def reset(self, seed: int) -> tuple[np.ndarray, dict]:
        return np.zeros((2, 35), np.float32), {}

    def step(self, action: np.ndarray) -> tuple:
        e0, e1 = self.ERRORS[self.k]
        state = np.zeros((2, 12))
        state[:, :4] = np.array([e0, e1]) + 0.5  # errors against a reference of 0.5
        info = {
            "state": state,
            "reference": np.full((2, 4), 0.5),
            "inputs": self.TRIM + np.array([self.INPUTS[self.k], np.full(6, 0.4)]),
            "saturated": np.array([self.k == 0, True]),
            "time_s": np.full(2, 0.01 * (self.k + 1)),
        }
        term = np.array([False, self.k == 1])
        trunc = np.array([self.k == 2, False])
        self.k += 1
        return np.zeros((2, 35), np.float32), np.zeros(2), term, trunc, info


def test_run_scenarios_metrics_on_a_scripted_env(monkeypatch: pytest.MonkeyPatch) -> None:
    """Per-episode metrics, number by number: max |e| of absolute errors (an episode with
    only negative errors has a positive max), effort and saturation as means over the
    episode's steps, RMS, crash time, and nothing counted after an episode's end."""
    import baselines.evaluate as ev

    monkeypatch.setattr(ev, "FlapMAVVectorEnv", _ScriptedVectorEnv)
    m = ev.run_scenarios("lqi", "hover", 0, 2, "default")
    np.testing.assert_allclose(m.max_error[0], [0.03, 0.02, 0.03, 0.04], rtol=1e-12)
    np.testing.assert_allclose(m.max_error[1], [0.02, 0.05, 0.0, 0.03], rtol=1e-12)
    np.testing.assert_allclose(m.effort, [0.05, 0.4], rtol=1e-12)
    np.testing.assert_allclose(m.saturation_fraction, [1 / 3, 1.0], rtol=1e-12)
    rms0 = np.sqrt(np.array([1 + 9 + 4, 4 + 1 + 4, 9 + 4 + 4, 16 + 1 + 4]) / 3) * 1e-2
    np.testing.assert_allclose(m.rms_error[0], rms0, rtol=1e-12)
    # RMS position: of x, y, z only (the heading error is not a position).
    np.testing.assert_allclose(m.rms_position[0], np.sqrt((14 + 9 + 17) / 3) * 1e-2, rtol=1e-12)
    np.testing.assert_allclose(m.rms_position[1], np.sqrt((1 + 25 + 4 + 1) / 2) * 1e-2, rtol=1e-12)
    assert m.crashed.tolist() == [False, True]
    np.testing.assert_allclose(m.duration_s, [0.03, 0.02], rtol=1e-12)
    assert np.isnan(m.crash_time_s[0]) and m.crash_time_s[1] == pytest.approx(0.02, rel=1e-12)


def _episodes(crashed: list[bool], rms_m: float) -> EpisodeMetrics:
    n = len(crashed)
    return EpisodeMetrics(
        rms_error=np.zeros((n, 4)),
        max_error=np.zeros((n, 4)),
        rms_position=np.full(n, rms_m),
        crashed=np.array(crashed),
        crash_time_s=np.where(crashed, 1.0, np.nan),
        effort=np.zeros(n),
        saturation_fraction=np.zeros(n),
        duration_s=np.ones(n),
        histories={
            0: {
                "time_s": np.zeros(1),
                "state": np.zeros((1, 12)),
                "reference": np.zeros((1, 4)),
                "inputs": np.zeros((1, 6)),
            }
        },
    )


def _fake_policy_and_flights(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, learned: object, fake_run: object
) -> None:
    """Point the report at a stand-in policy in `tmp_path` whose flights `fake_run` makes."""
    import baselines.report as rp

    monkeypatch.setattr(rp, "_check_control", lambda *a: None)
    monkeypatch.setattr(rp, "load_policy", lambda p: learned)
    monkeypatch.setattr(rp, "run_scenarios", fake_run)
    (tmp_path / "config.json").write_text(json.dumps({"task": "hover"}))


def test_robustness_grid_success_is_one_minus_crash_rate(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """Each grid cell (row: mass offset, column: α offset) holds 1 − the crash rate of its
    draws and their mean RMS, per policy (synthetic episodes in place of flights)."""
    import baselines.report as rp

    def fake_run(
        pol: object, task: str, seed: int, n: int, randomize: Randomization, **kw: object
    ) -> EpisodeMetrics:
        # The LQI flies the learned policy's env timing (the learned policy its own).
        assert kw.get("timing") == ("per_wing" if pol == "lqi" else None), (pol, kw)
        if seed != rp.GRID_SEED:  # not the grid
            return _episodes([False] * n, 1e-3)
        i, j = int(randomize.mass_scale > 1), int(randomize.alpha_scale > 1)
        crashes = 2 * i + j if pol == "lqi" else 3 - (2 * i + j)
        return _episodes([k < crashes for k in range(n)], 1e-3 * (1 + 2 * i + j))

    learned = types.SimpleNamespace(timing="per_wing")
    _fake_policy_and_flights(monkeypatch, tmp_path, learned, fake_run)
    cfg = ReportConfig(grid_points=2, grid_draws=4, held_out_draws=2, mission_draws=1, eps_values=(0.1,))
    grid = rp.build(tmp_path, cfg, progress=False)["robustness_grid"]
    assert grid["mass_offsets"] == [-0.45, 0.45] and grid["alpha_offsets"] == [-0.3, 0.3]
    assert grid["policies"]["LQI"]["success"] == [[1.0, 0.75], [0.5, 0.25]]
    assert grid["policies"]["LQI + residual"]["success"] == [[0.25, 0.5], [0.75, 1.0]]
    np.testing.assert_allclose(grid["policies"]["LQI"]["rms_position_m"], [[1e-3, 2e-3], [3e-3, 4e-3]])


def test_a_right_wing_policy_is_reported_against_both_lqi_timings(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A residual trained on the right-wing base gets a third row, the LQI with per-wing
    timing, flown with that timing in every section and paired with the residual."""
    import baselines.report as rp

    flown: list[tuple[str, object]] = []

    def fake_run(
        pol: object, task: str, seed: int, n: int, randomize: object, **kw: object
    ) -> EpisodeMetrics:
        flown.append(("learned" if pol is learned else str(pol), kw.get("timing")))
        rms = {("lqi", "right_wing"): 2e-3, ("lqi", "per_wing"): 3e-3, ("learned", None): 1e-3}[flown[-1]]
        return _episodes([False] * n, rms)

    learned = types.SimpleNamespace(timing="right_wing")
    _fake_policy_and_flights(monkeypatch, tmp_path, learned, fake_run)
    cfg = ReportConfig(grid_points=2, grid_draws=1, held_out_draws=3, mission_draws=1, eps_values=(0.1,))
    res = rp.build(tmp_path, cfg, progress=False)
    assert list(res["held_out"]["summary"]) == ["LQI", "LQI + residual", PER_WING_LQI]
    # Held-out, three missions, a 2 x 2 grid and one ε: 1 + 3 + 4 + 1 flights per policy.
    assert flown.count(("lqi", "right_wing")) == 9 and flown.count(("lqi", "per_wing")) == 9
    assert flown.count(("learned", None)) == 9 and len(flown) == 27
    pw = res["held_out"]["paired_with_per_wing_lqi"]["LQI + residual"]
    assert pw["rms_position_reduction"] == pytest.approx(1 - 1e-3 / 3e-3)


def test_headline_states_rates_in_percent_and_errors_in_mm() -> None:
    """The headline's crash rates are percentages (×100) and its RMS errors millimetres
    (×1e3), from synthetic summaries."""
    lqi = {"episodes": 200, "mean_rms_position_m": 0.012346, "crash_rate": 0.155}
    lrn = {"episodes": 200, "mean_rms_position_m": 0.00765, "crash_rate": 0.065}
    p = {
        "rms_position_reduction": 0.38,
        "both_survive": 160,
        "lqi_rms_position_both_survive_m": 0.0101,
        "learned_rms_position_both_survive_m": 0.0071,
        "rms_position_reduction_both_survive": 0.297,
        "learned_crashes_where_lqi_survives": 3,
        "lqi_crashes_where_learned_survives": 21,
    }
    res: dict[str, Any] = {
        "held_out": {
            "summary": {"LQI": lqi, "LQI + residual": lrn},
            "paired_with_lqi": {"LQI + residual": p},
            "task": "track",
            "seed": HELD_OUT_SEED,
        },
        "thesis_cases": {
            "nominal": {
                "LQI": {"mean_rms_position_m": 0.01134, "lost_at_s": None},
                "LQI + residual": {"mean_rms_position_m": 0.00456, "lost_at_s": None},
            }
        },
    }
    first = (
        "- Held-out draws (200, track task, default randomisation, seed 30000000): mean RMS position error "
        "LQI 12.35 mm, LQI + residual 7.65 mm: **38.0 % lower**"
    )
    both = "- On the 160 draws both survive: LQI 10.10 mm, LQI + residual 7.10 mm (29.7 % lower)."
    crashes = (
        "- Crash rate: LQI 15.5 %, LQI + residual 6.5 %; the learned policy crashes where LQI survives "
        "in 3 draws, and survives where LQI crashes in 21."
    )
    mission = (
        "- Thesis nominal mission (gentle prefilters, one flight): RMS position LQI 11.34 mm, "
        "LQI + residual 4.56 mm"
    )
    # Results without the session-28 keys: no interval, heading or per-wing lines.
    assert _headline(res) == [first + " (goal: ≥ 30 % lower).", both, crashes, mission + "."]
    # With them: the reduction's interval, the survivors' heading, the per-wing LQI, the mission's heading.
    p |= {
        "rms_position_reduction_ci95": (0.351, 0.412),
        "lqi_rms_phi_both_survive_rad": 0.00875,
        "learned_rms_phi_both_survive_rad": 0.01952,
        "lqi_median_rms_phi_both_survive_rad": 0.00119,
        "learned_median_rms_phi_both_survive_rad": 0.0173,
        "rms_phi_worse_fraction_both_survive": 0.834,
    }
    pw = dict(p, rms_position_reduction=0.256, rms_position_reduction_ci95=(0.22, 0.29))
    res["held_out"]["paired_with_per_wing_lqi"] = {"LQI + residual": pw}
    res["held_out"]["summary"][PER_WING_LQI] = {"mean_rms_position_m": 0.00563, "crash_rate": 0.14}
    res["thesis_cases"]["nominal"]["LQI"]["mean_rms_phi"] = 0.00346
    res["thesis_cases"]["nominal"]["LQI + residual"]["mean_rms_phi"] = 0.01688
    assert _headline(res) == [
        first + " [95 % paired bootstrap interval 35.1 to 41.2 %] (goal: ≥ 30 % lower).",
        both,
        "- Heading on those draws: RMS φ LQI 8.75 mrad (median 1.19), LQI + residual 19.52 mrad "
        "(median 17.30), 123.1 % higher; the residual's heading is worse on 83 % of them.",
        crashes,
        "- Against the LQI with per-wing timing (an update at each wing's cycle start, the stronger LQI "
        "baseline; the residual's base updates once per right-wing cycle): 5.63 mm, crash rate 14.0 %; "
        "LQI + residual 25.6 % lower [95 % paired bootstrap interval 22.0 to 29.0 %], crashes where it "
        "survives 3, survives where it crashes 21; heading on the 160 draws both fly: RMS φ 8.75 mrad "
        "against the residual's 19.52.",
        mission + "; RMS heading LQI 3.46 mrad, LQI + residual 16.88 mrad.",
    ]


@pytest.mark.skipif(not SHIPPED.exists(), reason="no shipped policy")
def test_shipped_policy_mission_validation_as_docs_envs_md_re_measures_it() -> None:
    """docs/envs.md: re-flown with the current build, the shipped ensemble loses 2 of its
    validation missions (seed 900000, default randomisation, 60 s) that the LQI flies:
    draws 3 and 18 (validation.json, written at training time, says 1)."""
    pol = load_policy(SHIPPED)
    for i in (3, 18):
        learned = run_scenarios(pol, "mission", 900_000 + i, 1, "default", duration_s=60.0)
        lqi = run_scenarios("lqi", "mission", 900_000 + i, 1, "default", duration_s=60.0)
        assert learned.crashed.tolist() == [True] and lqi.crashed.tolist() == [False], i


def test_report_names_the_model_it_flies(smoke_run: Path, tmp_path: Path) -> None:
    """A run directory flies its final model.zip, `best/` the validated choice, a member
    its checkpoint: the report says which (a session-25 review found a run directory
    described as `best/`), and points to a training curve only when it drew one."""
    import shutil

    from baselines.report import _policy_kind

    assert _policy_kind(smoke_run) == "final"
    assert _policy_kind(smoke_run / "best") == "best"
    assert _policy_kind(smoke_run / "ensemble" / "step_1024") == "checkpoint"
    assert _policy_kind(tmp_path) == "model"
    quick = ReportConfig(held_out_draws=2, quick=True)
    md = write_report(smoke_run, tmp_path / "final", quick)[0].read_text()
    assert "the policy is the run's final model (its `model.zip` after all its steps" in md
    assert "see the training curve" in md and "## Training curve" in md
    md = write_report(smoke_run / "best", tmp_path / "best", quick)[0].read_text()
    assert "the policy is the checkpoint that scored best" in md and "## Training curve" in md
    shutil.copytree(smoke_run / "best", tmp_path / "lone")
    md = write_report(tmp_path / "lone", tmp_path / "lone_report", quick)[0].read_text()
    assert "the policy is the model in that directory, whose place in its run is not recorded)." in md
    assert "see the training curve" not in md and "## Training curve" not in md


def test_cli_train_says_what_it_runs_only_once_accepted(
    smoke_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`flapmav train` printed "training ppo ..." before refusing an --out that holds a
    run (session-25 review): the line now comes once the run is accepted."""
    from flapmav_env import cli

    with pytest.raises(SystemExit) as stop:
        cli.main(["train", "--config", str(smoke_run / "config.json"), "--out", str(smoke_run)])
    out, err = capsys.readouterr()
    assert stop.value.code == 2 and "already holds a training run" in err
    assert "training" not in out and "resuming" not in out


def test_confirmation_pairs_draws_and_reads_the_heading_on_the_draws_both_fly(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """`baselines.confirm`: crashes paired draw by draw across both seed sets, the heading
    averaged over the draws both fly only, missions counted, the base's timing passed on."""
    import baselines.confirm as cf

    learned = types.SimpleNamespace(timing="right_wing")
    timings: set[object] = set()

    def fake_run(
        pol: object, task: str, seed: int, n: int, randomize: object, **kw: object
    ) -> EpisodeMetrics:
        timings.add(kw["timing"])
        k = np.arange(n)
        if task == "mission":
            return _episodes(list(k < (3 if pol is learned else 5)), 1e-3)
        # LQI crashes draws 0-9 of each set, the policy draws 5-6; heading 1 / 2 mrad.
        m = _episodes(
            list(k < 10) if pol == "lqi" else list((k >= 5) & (k < 7)), 2e-3 if pol == "lqi" else 1e-3
        )
        m.rms_error[:, 3] = np.where(k % 2 == 0, 1e-3, 3e-3) * (1 if pol == "lqi" else 2)
        return m

    monkeypatch.setattr(cf, "load_policy", lambda p: learned)
    monkeypatch.setattr(cf, "run_scenarios", fake_run)
    c = cf.confirm("x", "per_wing")
    assert timings == {"per_wing"}
    assert c.draws == 4000 and c.lqi_crashes == 20 and c.policy_crashes == 4
    assert c.lost_where_lqi_flies == 0 and c.saved == 16 and c.reduction == pytest.approx(0.5)
    # Both fly draws 10..1999 of each set: half at 1 mrad, half at 3 (LQI), twice that (policy).
    assert c.lqi_heading_both_fly_rad == pytest.approx(
        2e-3
    ) and c.policy_heading_both_fly_rad == pytest.approx(4e-3)
    assert (c.missions_lost, c.lqi_missions_lost) == (3, 5)
    assert cf.confirm("x").lost_where_lqi_flies == 0 and timings == {"per_wing", "right_wing"}
    assert "reduction 50.0 %" in c.summary()
