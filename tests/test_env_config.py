"""``shield eval --env-config``: highway-env's config and the reference environments' keyword
arguments reach the environment and the report; bad configurations are one line on stderr."""

from __future__ import annotations

import json

import pytest
from test_cli_misuse import refused

from shield.cli.main import main
from shield.evaluation.environments import env_kwargs, make_env, read_env_config

ENV = "barrier_shield/IntegratorObstacles-v0"
HIGHWAY = "highway-fast-v0"


def test_a_highway_config_reaches_the_environment_and_the_report(tmp_path, capsys):
    config = tmp_path / "dense.yaml"
    config.write_text("vehicles_density: 2.0\nlanes_count: 3\npolicy_frequency: 2\n")
    out = tmp_path / "run"
    argv = ["eval", "--env", HIGHWAY, "--policy", "random", "--episodes", "1", "--max-steps",
            "2", "--env-config", str(config), "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    report = json.loads((out / "report.json").read_text())
    wanted = {"config": {"vehicles_density": 2.0, "lanes_count": 3, "policy_frequency": 2}}
    assert report["config"]["env_kwargs"] == wanted
    assert '"vehicles_density": 2.0' in (out / "report.md").read_text()
    env = make_env(HIGHWAY, **wanted)
    env.reset(seed=0)
    assert env.unwrapped.config["lanes_count"] == 3
    assert len(env.unwrapped.road.network.lanes_list()) == 3
    # a resumed run must have the same configuration
    other = ["--env-config", '{"vehicles_density": 1.0}']
    refused(capsys, [*argv[:-4], *other, "--out", str(out), "--resume"], "vehicles_density")


def test_keyword_arguments_reach_a_reference_environment(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["eval", "--env", ENV, "--policy", "random", "--episodes", "1",
            "--env-config", '{"max_steps": 3, "dt": 0.2}', "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    report = json.loads((out / "report.json").read_text())
    assert report["config"]["env_kwargs"] == {"max_steps": 3, "dt": 0.2}
    assert report["summary"]["shielded"]["steps"] == 3  # the env's own limit of 3 steps


def test_the_two_forms_of_a_highway_config_are_the_same():
    assert env_kwargs(HIGHWAY, {"lanes_count": 2}) == env_kwargs(
        HIGHWAY, {"config": {"lanes_count": 2}}
    )


@pytest.mark.parametrize(
    ("env", "config", "message"),
    [
        (HIGHWAY, '{"vehicle_density": 2}', "did you mean 'vehicles_density'?"),
        (HIGHWAY, '{"action": {"type": "Nope"}}', "Unknown action type"),
        (HIGHWAY, '{"lanes_count": -1}', "cannot be made with the configuration"),
        (HIGHWAY, '{"config": 3}', "must be an object"),
        (HIGHWAY, "{bad", "not valid JSON"),
        (HIGHWAY, "[1, 2]", "must hold an object"),
        (HIGHWAY, "no-such-file.yaml", "neither inline JSON"),
        (ENV, '{"dtt": 0.2}', "unexpected keyword argument 'dtt'"),
        (ENV, '{"dt": NaN}', "JSON data"),
    ],
)
def test_bad_configurations_are_refused_in_one_line(tmp_path, capsys, env, config, message):
    argv = ["eval", "--env", env, "--policy", "random", "--episodes", "1", "--max-steps", "2",
            "--env-config", config, "--out", str(tmp_path / "run")]  # fmt: skip
    refused(capsys, argv, message)
    assert not (tmp_path / "run" / "config.json").exists()


def test_a_configuration_file_must_be_json_or_yaml_of_an_object(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("- a\n- b\n")
    with pytest.raises(ValueError, match="must hold an object"):
        read_env_config(str(path))
    path.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ValueError, match="not a JSON or YAML configuration"):
        read_env_config(str(path))
    path = tmp_path / "c.json"
    path.write_text('{"a": 1')
    with pytest.raises(ValueError, match="not a JSON or YAML configuration"):
        read_env_config(str(path))
