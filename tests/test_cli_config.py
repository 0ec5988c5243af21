"""The generated command-line options: every config field, over a preset, one-line errors."""

import io
import json

import draccus
import pytest

from siamgrasp.cli import main
from siamgrasp.cli.config_bridge import parse_config
from siamgrasp.errors import ConfigError
from siamgrasp.pipeline.collect import CollectOptions
from siamgrasp.pipeline.run_config import MEDIUM, PRESETS, RunConfig
from siamgrasp.worlds import DEFAULT_WORLD, in_world


def test_options_override_the_preset_and_keep_the_rest():
    args = ["--n_env", "10", "--ssd.train.batch_size", "8", "--world.optimum", "left"]
    config = parse_config(RunConfig, args, base=MEDIUM)
    assert (config.n_env, config.ssd.train.batch_size, config.world.optimum) == (10, 8, "left")
    assert config.train_ssd.iterations == MEDIUM.train_ssd.iterations
    assert config.sn.train_steps == MEDIUM.sn.train_steps  # a nested preset value stays
    assert config.ssd.train.lr == MEDIUM.ssd.train.lr


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_a_preset_with_no_options_is_itself(name):
    # Provenance keys are built from configs: the round trip must not change one.
    assert parse_config(RunConfig, [], base=PRESETS[name]) == PRESETS[name]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--n_obj", "abc"], "n_obj"),
        (["--n_obj", "0"], "CollectConfig.n_obj must be > 0"),
        (["--world.object", "teapot"], "teapot"),
        (["--policy.angle_spread_deg", "nan"], "angle_spread_deg"),
        (["--no_such_field", "1"], "unrecognized"),
    ],
)
def test_bad_values_are_one_line_config_errors(args, message):
    with pytest.raises(ConfigError, match=message) as caught:
        parse_config(CollectOptions, args)
    assert "\n" not in str(caught.value)


def test_print_config_is_a_config_file_for_the_same_run(tmp_path, capsys):
    argv = ["run", "--root", str(tmp_path), "--preset", "medium", "--n_env", "7"]
    assert main([*argv, "--print-config"]) == 0
    printed = tmp_path / "config.yaml"
    printed.write_text(capsys.readouterr().out)
    with printed.open() as stream:
        loaded = draccus.load(RunConfig, stream)
    # `run` lays the preset in the default world before the options.
    assert loaded == parse_config(RunConfig, ["--n_env", "7"], base=in_world(MEDIUM, DEFAULT_WORLD))
    assert not (tmp_path / "runs").exists() and list(tmp_path.iterdir()) == [printed]
    # It only resolves the options, so it needs no run directory.
    assert main(["run", "--preset", "medium", "--n_env", "7", "--print-config"]) == 0
    assert draccus.load(RunConfig, io.StringIO(capsys.readouterr().out)) == loaded


def test_help_lists_every_field_with_its_comment(capsys):
    assert main(["run", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--ssd.train.augment.max_rotation_deg" in out and "--world.physics.timestep" in out
    assert "N_env: scenes of the online loop" in out
    # Every stage's own settings are reachable from `run` (the stage configs are nested).
    for option in ("--presample.optimal_fraction", "--train_ssd.torch_threads", "--collect.n_obj"):
        assert option in out


def test_a_nested_stage_setting_reaches_its_stage():
    args = ["--presample.max_retries", "3", "--evaluate.trials_per_setup", "2"]
    config = parse_config(RunConfig, args, base=MEDIUM)
    assert (config.presample.max_retries, config.evaluate.trials_per_setup) == (3, 2)
    assert config.collect == MEDIUM.collect
    with pytest.raises(ConfigError, match=r"collect\.n_obj must be <= world\.max_objects"):
        parse_config(RunConfig, ["--collect.n_obj", "5", "--world.max_objects", "3"], base=MEDIUM)


def test_the_method_is_set_in_one_place(tmp_path, capsys):
    argv = ["run", "--root", str(tmp_path), "--ssd.loss.potential_alpha", "false"]
    assert main(argv) == 2
    assert "set method instead" in capsys.readouterr().err
    argv = ["compare", "--root", str(tmp_path), "--method", "baseline"]
    assert main(argv) == 2
    assert "--objects and --optima" in capsys.readouterr().err


def test_stdout_holds_only_the_result(tmp_path, capsys):
    assert main(["collect", "--root", str(tmp_path), "--episodes", "1", "--n_obj", "1",
                 "--max_attempts", "1"]) == 0  # fmt: skip
    logged = capsys.readouterr()
    assert logged.out == "" and "collect: wrote trials@v1" in logged.err
    assert main(["versions", "--root", str(tmp_path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["name"] == "trials"  # one JSON object per line
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("siamgrasp ")
