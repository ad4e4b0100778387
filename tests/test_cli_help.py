"""The command line documents itself: every option's default in its help, the pipeline template."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

import aetool
from aetool.cli import COMMANDS, build_parser, main
from aetool.signal.crank import CrankSettings
from aetool.signal.pipeline import PipelineConfig, parse_config


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_command_is_installed():
    assert set(_subparsers()) == set(COMMANDS)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_optional_value_states_its_default(name):
    """An option that takes a value and may be left out says what happens then."""
    parser = _subparsers()[name]
    one_of = {
        id(a) for g in parser._mutually_exclusive_groups if g.required for a in g._group_actions
    }
    missing = []
    for action in parser._actions:
        if not action.option_strings or action.required or action.nargs == 0:
            continue  # positionals, required options, flags (store_true, --help)
        if id(action) in one_of:
            continue  # one of a required choice (wear: --position-mm or --image)
        if "default" not in (action.help or ""):
            missing.append(action.option_strings[-1])
    assert missing == [], f"aetool {name}: no default in the help of {missing}"


def test_top_level_help_shows_the_chain(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    chain = [out.index(f"aetool {cmd} ") for cmd in ("ingest", "process", "simulate", "validate")]
    assert chain == sorted(chain)  # in the order a user runs them
    assert "exit codes" in out.lower()


def test_print_default_config_is_the_defaults(capsys):
    assert main(["process", "--print-default-config"]) == 0
    text = capsys.readouterr().out
    cfg = parse_config(text, Path("pipeline.toml"))
    defaults = PipelineConfig()
    for section in (
        "chunk_samples",
        "channel",
        "dtype",
        "threads",
        "highpass",
        "denoise",
        "angle",
        "stft",
        "events",
        "clipping",
    ):
        assert getattr(cfg, section) == getattr(defaults, section), section
    # [crank] holds overrides of the recording's own settings: the template's are the decoder's
    crank_defaults = CrankSettings()
    assert cfg.crank, "the template lists the [crank] decoding limits"
    for key, value in cfg.crank.items():
        assert getattr(crank_defaults, key) == value, key


def test_print_default_config_json_names_the_packaged_file(capsys):
    assert main(["process", "--print-default-config", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    path = Path(payload["path"])
    # package data, found wherever aetool is installed (not a file of the source checkout)
    assert path.is_relative_to(Path(aetool.__file__).parent)
    assert path.read_text(encoding="utf-8") == payload["toml"]


def test_process_without_store_is_one_line(capsys):
    assert main(["process"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "STORE.h5" in err
