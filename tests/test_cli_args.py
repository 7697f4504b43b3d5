"""roadside.cli_args: a command line from a dataclass (the training scripts' flags)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import pytest

from roadside.cli_args import dataclass_parser, field_docs, flags_of, parse_dataclass


@dataclass(frozen=True)
class Args:
    env_id: str = "roadside/CarRacing-v0"
    """gymnasium id of the env

    (a second paragraph is not part of the help)"""
    seed: int = 1
    """seed of torch and numpy"""
    lr: float = 3e-4
    """Adam learning rate, 100% of it"""
    out: Path = Path("runs/x.pt")
    """where to write"""
    render: bool = False
    """draw frames"""
    budget: Optional[float] = None  # noqa: UP045  (the typing spelling must work too)
    """an optional float"""
    limit: int | None = None
    """an optional int"""
    seeds: tuple[int, ...] = (1, 2)
    """any number of seeds"""
    offset: tuple[float, float] = (0.0, 0.5)
    """exactly two floats"""
    name: str = field(default="run", metadata={"help": "from the metadata"})
    """the metadata wins over the docstring"""


@dataclass
class Required:
    steps: int
    """required: there is no default"""
    tags: tuple[str, ...] = field(default_factory=tuple)


def test_flags_of_parse_back_into_the_same_args_and_name_only_what_differs():
    changed = Args(seed=7, lr=1e-3, render=True, budget=0.5, seeds=(4, 5, 6), offset=(1.0, 2.5))
    flags = flags_of(changed)
    assert parse_dataclass(Args, flags) == changed
    assert flags[:4] == ["--seed", "7", "--lr", "0.001"]
    assert "--env-id" not in flags and "--out" not in flags  # at their defaults
    assert flags_of(Args()) == []
    assert flags_of(Args(), always=("env_id",)) == ["--env-id", "roadside/CarRacing-v0"]
    assert "--seed" not in flags_of(changed, skip=("seed",))
    assert parse_dataclass(Args, flags_of(Args(render=False, seeds=(1, 2)))) == Args()


def test_defaults_when_no_flag_is_given():
    assert parse_dataclass(Args, []) == Args()


def test_flags_are_field_names_with_dashes_and_values_get_the_field_type():
    args = parse_dataclass(Args, [
        "--env-id", "roadside/HighwayRoad-v0", "--seed", "7", "--lr", "1e-3", "--out", "a/b.pt",
        "--render", "--budget", "0.5", "--limit", "3", "--seeds", "4", "5", "6",
        "--offset", "1", "2.5", "--name", "other",
    ])
    assert args == Args(env_id="roadside/HighwayRoad-v0", seed=7, lr=1e-3, out=Path("a/b.pt"),
                        render=True, budget=0.5, limit=3, seeds=(4, 5, 6), offset=(1.0, 2.5),
                        name="other")
    assert type(args.seed) is int and type(args.lr) is float and isinstance(args.out, Path)
    assert parse_dataclass(Args, ["--no-render"]).render is False


def test_help_comes_from_metadata_or_the_docstring_under_the_field(capsys):
    assert field_docs(Args)["env_id"] == "gymnasium id of the env"
    with pytest.raises(SystemExit) as exit_:
        parse_dataclass(Args, ["--help"], description="Train something")
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "Train something" in text
    assert "--env-id ENV_ID gymnasium id of the env (default: roadside/CarRacing-v0)" in text
    assert "second paragraph" not in text
    assert "Adam learning rate, 100% of it (default: 0.0003)" in text
    assert "from the metadata (default: run)" in text and "metadata wins" not in text
    assert "--render, --no-render" in text


@pytest.mark.parametrize("argv", [
    ["--seed", "one"], ["--lr", "fast"], ["--seeds"], ["--offset", "1"], ["--limit", "2.5"],
    ["--no-such-flag", "1"], ["--env_id", "x"],  # the flags' spelling is dashes only
])
def test_a_bad_value_is_argparse_error_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exit_:
        parse_dataclass(Args, argv)
    assert exit_.value.code == 2
    assert "error:" in capsys.readouterr().err


def test_a_field_without_default_is_required():
    assert parse_dataclass(Required, ["--steps", "3"]) == Required(steps=3)
    assert parse_dataclass(Required, ["--steps", "3", "--tags", "a", "b"]).tags == ("a", "b")
    with pytest.raises(SystemExit) as exit_:
        parse_dataclass(Required, [])
    assert exit_.value.code == 2


def test_unsupported_types_are_a_type_error_naming_the_field():
    @dataclass
    class Bad:
        weights: dict = dataclasses.field(default_factory=dict)

    with pytest.raises(TypeError, match="'weights'"):
        parse_dataclass(Bad, [])
    with pytest.raises(TypeError, match="dataclass"):
        parse_dataclass(int, [])


@pytest.mark.parametrize("module", ["roadside.baselines.train_victim",
                                    "roadside.baselines.train_highway_victim",
                                    "roadside.attacks.worldmodel.train"])
def test_the_scripts_keep_their_flags(module):
    """Every field of each script's Args is a flag spelled as before; its default is kept."""
    import importlib

    script = importlib.import_module(module)
    parser = dataclass_parser(script.Args)
    flags = {a.dest: a for a in parser._actions if a.dest != "help"}
    for f in dataclasses.fields(script.Args):
        flag = f"--{f.name.replace('_', '-')}"
        expected = [flag, f"--no-{flag[2:]}"] if isinstance(f.default, bool) else [flag]  # a switch: both spellings
        assert flags[f.name].option_strings == expected
        assert flags[f.name].default == f.default and flags[f.name].help
    assert parse_dataclass(script.Args, []) == script.Args()


def test_the_helper_imports_nothing_of_roadside():
    code = ("import sys, importlib.util; spec = importlib.util.spec_from_file_location('c', sys.argv[1]);"
            "m = importlib.util.module_from_spec(spec); sys.modules['c'] = m; spec.loader.exec_module(m);"
            "print(sorted(n for n in sys.modules if n.startswith('roadside')))")
    path = Path(__file__).parents[1] / "roadside" / "cli_args.py"
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
