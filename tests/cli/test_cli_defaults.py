"""The command line's defaults are RenderSettings' defaults (generated from the dataclass, never restated)."""

from __future__ import annotations

import argparse
import dataclasses
import re
from enum import Enum

import pytest

from warp_rt.cli.commands import build_parser, rays_settings, render_settings
from warp_rt.core.settings import RenderSettings

#: Fields the command line sets on purpose from something other than the dataclass default.
CLI_CHOSEN = {"progress"}  # a progress bar when stderr is a terminal

#: The shortest command line of each command that takes RenderSettings options.
MINIMAL = {"render": ["render", "s.usda", "-o", "x.exr"], "rays": ["rays", "s.usda"], "info": ["info", "s.usda"],
           "cost": ["cost", "s.usda"]}


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _cli(value):
    return value.value if isinstance(value, Enum) else value


def _differences(settings: RenderSettings, expected: RenderSettings) -> dict:
    return {f.name: (getattr(settings, f.name), getattr(expected, f.name)) for f in dataclasses.fields(RenderSettings)
            if f.name not in CLI_CHOSEN and getattr(settings, f.name) != getattr(expected, f.name)}


def test_render_with_no_options_is_the_default_settings():
    args = build_parser().parse_args(["render", "s.usda", "-o", "x.exr"])
    assert _differences(render_settings(args), RenderSettings().validate()) == {}


def test_rays_with_no_options_is_the_default_settings_without_aovs():
    args = build_parser().parse_args(["rays", "s.usda"])
    assert _differences(rays_settings(args), RenderSettings(aovs=()).validate()) == {}


def test_every_settings_option_defaults_to_the_field_and_says_so():
    """Each option whose dest is a RenderSettings field (or its ``no_`` switch) has the field's default,
    and a "(default X)" in its help names that value."""
    defaults = RenderSettings()
    names = {f.name for f in dataclasses.fields(RenderSettings)}
    checked = []
    parser = build_parser()
    for command, sub in _subparsers(parser).items():
        if command not in MINIMAL:
            continue
        parsed = vars(parser.parse_args(MINIMAL[command]))
        dests = {a.dest for a in sub._actions}
        for dest in sorted(dests):
            if dest.startswith("no_") and dest[3:] in names:  # --no-shadows: the switch's off state is the default
                assert getattr(defaults, dest[3:]) is True and parsed[dest] is False, (command, dest)
                checked.append((command, dest))
                continue
            if dest not in names or (dest == "spp" and command == "render"):  # render --spp: None, see below
                continue
            expected = _cli(getattr(defaults, dest))
            assert parsed[dest] == expected, (command, dest, parsed[dest], expected)
            if expected is not None and not isinstance(expected, bool):  # "(default 8)"; one of a shared dest says it
                text = f"{expected:g}" if isinstance(expected, float) else str(expected)
                helps = [a.help or "" for a in sub._actions if a.dest == dest]
                assert any(m == text for h in helps for m in re.findall(r"\(default ([^);]+)", h)), (command, dest, helps)
            checked.append((command, dest))
    # the test looked at the options it is about (it cannot pass by finding none)
    for needed in [("render", "integrator"), ("render", "max_depth"), ("render", "glossy_samples"),
                   ("render", "fresnel"), ("render", "sampler"), ("render", "device"), ("render", "no_shadows"),
                   ("rays", "device"), ("rays", "spp"), ("info", "integrator"), ("cost", "device")]:
        assert needed in checked, needed


def test_render_spp_default_is_the_fields_and_the_cap_with_a_budget():
    from warp_rt.cli.commands import DEFAULT_SPP_CAP

    parse = build_parser().parse_args
    assert render_settings(parse(["render", "s.usda", "-o", "x.exr"])).spp == RenderSettings().spp
    assert render_settings(parse(["render", "s.usda", "-o", "x.exr", "--time-budget", "2"])).spp == DEFAULT_SPP_CAP


@pytest.mark.parametrize("field, value", [("max_depth", 3), ("glossy_samples", 2)])
def test_changed_dataclass_default_reaches_the_command_line(monkeypatch, field, value):
    """The defaults are read from the dataclass: change the field's default and the parser follows."""
    import warp_rt.cli.commands as cli

    monkeypatch.setattr(cli, "_DEFAULTS", dataclasses.replace(RenderSettings(), **{field: value}))
    args = cli.build_parser().parse_args(["render", "s.usda", "-o", "x.exr"])
    assert getattr(args, field) == value
