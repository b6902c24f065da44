"""cli/options: the device and sensor options are added by one helper, so every command spells them alike."""

from __future__ import annotations

import argparse

import pytest

from warp_rt.cli.commands import build_parser

DEVICE_COMMANDS = {"render": ["render", "s.usda", "-o", "x.exr"], "rays": ["rays", "s.usda"],
                   "cost": ["cost", "s.usda"], "warmup": ["warmup"],
                   "lidar": ["lidar", "s.usda", "--sensor", "/L", "-o", "c.ply"],
                   "radar": ["radar", "s.usda", "--sensor", "/R", "--preset", "ti_awr1843", "-o", "d.ply"]}


def _actions(parser: argparse.ArgumentParser, command: str) -> dict[str, argparse.Action]:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
    return {opt: a for a in sub._actions for opt in a.option_strings}


@pytest.mark.parametrize("device", ["", "cuda:1"])
def test_every_command_takes_the_same_device_option(monkeypatch, device):
    monkeypatch.setenv("WARP_RT_DEVICE", device)
    parser = build_parser()
    expected = device or "cpu"
    helps = set()
    for command, argv in DEVICE_COMMANDS.items():
        assert parser.parse_args(argv).device == expected, command
        helps.add(_actions(parser, command)["--device"].help)
        threads = _actions(parser, command).get("--threads")
        assert (threads is None) == (command in ("rays", "warmup")), command
        if threads is not None:
            assert parser.parse_args(argv).threads is None
            assert parser.parse_args(argv + ["--threads", "3"]).threads == 3
    assert helps == {f"Warp device: cpu or cuda ($WARP_RT_DEVICE, else cpu) (default {expected})"}


def test_sensor_commands_share_seed_axes_and_ascii():
    parser = build_parser()
    for command in ("lidar", "radar"):
        argv = DEVICE_COMMANDS[command]
        args = parser.parse_args(argv)
        assert (args.seed, args.sensor_axes, args.ascii) == (0, "rep103", False)
        args = parser.parse_args(argv + ["--seed", "7", "--sensor-axes", "camera", "--ascii"])
        assert (args.seed, args.sensor_axes, args.ascii) == (7, "camera", True)
    assert _actions(parser, "lidar")["--seed"].help == _actions(parser, "radar")["--seed"].help


def test_a_bad_thread_count_is_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(DEVICE_COMMANDS["lidar"] + ["--threads", "many"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.strip() == "warp-rt: error: argument --threads: expected an integer, got 'many'"
