"""The README and the documentation site: they build, and every ``warp-rt`` command they show runs.

* ``mkdocs build --strict`` passes (a broken link, a missing page or image, a docstring
  mkdocstrings cannot render fails it).
* Every fenced ``warp-rt ...`` command of README.md and of the docs pages' bash blocks is
  parsed by the CLI's own parser (an option the CLI does not accept fails), and the README's
  commands are run, made small (size, samples, tiles) and writing into ``tmp_path``.
* The option synopses of docs/cli.md name only options the command accepts.
* The Python examples of the README and the docs pages run as shown.
* README.md has at most 300 lines, and nothing is organised by development period.

The two tests that run the commands are marked ``slow`` (a fresh interpreter per command); the
parse checks, which catch an option the CLI does not accept, are not.
"""

from __future__ import annotations

import io
import os
import re
import shlex
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
from paths import REPO

REPO = REPO
README = REPO / "README.md"
DOCS = REPO / "docs"
MAX_README_LINES = 300

FENCE = re.compile(r"^```([\w-]*)[^\n]*\n(.*?)^```", re.MULTILINE | re.DOTALL)
SHELL_LANGS = ("bash", "sh", "shell", "console")

#: Options whose value is a file or folder the command writes: redirected into tmp_path.
OUTPUT_OPTIONS = ("-o", "--output", "--png", "--screenshot", "--range-image", "--save", "--out")
#: Options made small for the test run (value -> at most this).
SMALL_CAPS = {"--width": 48, "--height": 48, "--spp": 4, "--tile": 16, "--reference-spp": 16, "--frames": 1}
#: Per sub-command: tighter caps, and options added when absent.
COMMAND_CAPS = {"cost": {"--width": 16, "--height": 16}}
COMMAND_EXTRAS = {"cost": ["--reference-spp", "16"]}
#: Sub-commands whose image size is tied to other arguments (pixel coordinates): size kept.
KEEP_SIZE = ("rays",)


def fenced_blocks(text: str, langs: tuple[str, ...]) -> list[str]:
    """Bodies of the fenced code blocks whose info string is one of ``langs``."""
    return [body for lang, body in FENCE.findall(text) if lang in langs]


def warp_rt_commands(text: str) -> list[list[str]]:
    """Argument vectors (without ``warp-rt``) of every ``warp-rt`` command in the text's shell blocks.

    Continuation lines (a trailing backslash) are joined; a line is split on ``&&`` and ``;``, so
    ``... && warp-rt render ...`` counts; ``#`` comments are dropped.
    """
    commands = []
    for body in fenced_blocks(text, SHELL_LANGS):
        for line in body.replace("\\\n", " ").splitlines():
            for segment in re.split(r"&&|;", line):
                words = shlex.split(segment, comments=True)
                if words and words[0] == "warp-rt":
                    commands.append(words[1:])
    return commands


def parse_error(argv: list[str]) -> str | None:
    """The one-line error the warp-rt parser gives for ``argv``, or None when it accepts it."""
    from warp_rt.cli.commands import build_parser

    err = io.StringIO()
    try:
        with redirect_stderr(err), redirect_stdout(io.StringIO()):
            build_parser().parse_args(argv)
    except SystemExit as exc:
        if exc.code:
            return err.getvalue().strip() or f"exit code {exc.code}"
    return None


def small(argv: list[str], out_dir: Path) -> list[str]:
    """``argv`` made small: sizes, samples and tiles capped, outputs written into ``out_dir``."""
    out = list(argv)
    caps = {**SMALL_CAPS, **COMMAND_CAPS.get(out[0], {})}
    for i, word in enumerate(out[:-1]):
        value = out[i + 1]
        if word in OUTPUT_OPTIONS:
            out[i + 1] = str(out_dir / Path(value).name)
        elif word in caps and not (out[0] in KEEP_SIZE and word in ("--width", "--height")):
            out[i + 1] = str(min(int(value), caps[word]))
    extras = COMMAND_EXTRAS.get(out[0], [])
    if extras and extras[0] not in out:
        out += extras
    return out


def run_cli(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-m", "warp_rt.cli", *argv], check=False, cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def doc_pages() -> list[Path]:
    return sorted(DOCS.rglob("*.md"))


# --- the site ------------------------------------------------------------------------------------------------


@pytest.mark.subprocess
def test_mkdocs_build_strict(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings_handlers.python")
    site = tmp_path / "site"
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(REPO / "mkdocs.yml"),
                           "-d", str(site)], check=False, cwd=REPO, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, NO_MKDOCS_2_WARNING="1"))
    assert proc.returncode == 0, proc.stderr[-4000:]
    for page in ("index.html", "architecture/index.html", "performance/index.html", "changelog/index.html"):
        assert (site / page).is_file(), page
    api = (site / "api" / "index.html").read_text()
    assert "load_stage" in api and "RenderSettings" in api  # generated from the docstrings
    assert "Keep a Changelog" in (site / "changelog" / "index.html").read_text()  # CHANGELOG.md included


def nav_pages(entry) -> set[str]:
    """The page paths of a (nested) mkdocs nav."""
    if isinstance(entry, str):
        return {entry}
    if isinstance(entry, dict):
        return set().union(*(nav_pages(v) for v in entry.values()))
    return set().union(*(nav_pages(v) for v in entry))


def test_every_page_is_in_the_nav():
    """A page left out of the nav is unreachable; mkdocs only reports it at INFO level (one nav line adds it)."""
    yaml = pytest.importorskip("yaml")
    nav = nav_pages(yaml.safe_load((REPO / "mkdocs.yml").read_text())["nav"])
    pages = {p.relative_to(DOCS).as_posix() for p in doc_pages()}
    assert pages - nav == set(), "pages missing from mkdocs.yml's nav"
    assert nav - pages == set(), "nav entries without a page"


def test_readme_links_resolve():
    text = README.read_text()
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [t for t in targets if not re.match(r"[a-z]+://", t)]
    assert local, "the README links into the docs"
    missing = [t for t in local if not (REPO / t).exists()]
    assert missing == []


# --- the README ----------------------------------------------------------------------------------------------


def test_readme_is_short_and_has_no_history():
    text = README.read_text()
    assert len(text.splitlines()) <= MAX_README_LINES
    setup = '```bash\npython3 -m venv .venv && . .venv/bin/activate && pip install -e ".[dev]" && warp-rt render'
    assert setup in text
    assert "```bash\n. .venv/bin/activate && python -m pytest -q\n```" in text  # .ci/run runs this command


@pytest.mark.parametrize("path", [README, REPO / "CHANGELOG.md", *doc_pages()], ids=lambda p: p.name)
def test_nothing_is_organised_by_development_period(path):
    text = path.read_text()
    assert not re.search(r"^#+ .*\bsession\b", text, re.MULTILINE | re.IGNORECASE), "a 'Session' heading"
    assert not re.search(r"\bsession[ -]\d", text, re.IGNORECASE), "a 'session N' note"


# --- the commands --------------------------------------------------------------------------------------------


def test_the_command_checker_fails_on_an_unknown_option():
    (argv,) = warp_rt_commands("```bash\nwarp-rt render stages/cornell_box.usda -o a.exr --no-such-option\n```\n")
    assert argv[0] == "render"
    assert "unrecognized arguments: --no-such-option" in parse_error(argv)
    assert "invalid choice" in parse_error(["render", "x.usda", "-o", "x.exr", "--integrator", "photon"])
    assert parse_error(["render", "x.usda", "-o", "x.exr", "--width", "8"]) is None


def test_command_extraction_joins_lines_and_chains(tmp_path):
    text = "```bash\nexport A=1 && warp-rt info a.usda  # what it holds\nwarp-rt lidar s.usda --sensor /L \\\n" \
           "    -o c.ply --frames 3\nray start --head\n```\n```python\nwarp-rt = 1\n```\n"
    assert warp_rt_commands(text) == [["info", "a.usda"], ["lidar", "s.usda", "--sensor", "/L", "-o", "c.ply",
                                                             "--frames", "3"]]
    assert small(["lidar", "s.usda", "-o", "out/c.ply", "--frames", "3"], tmp_path) == \
        ["lidar", "s.usda", "-o", str(tmp_path / "c.ply"), "--frames", "1"]
    assert small(["rays", "s.usda", "--width", "160", "--spp", "64"], tmp_path) == \
        ["rays", "s.usda", "--width", "160", "--spp", "4"]
    assert small(["cost", "s.usda", "--out", "c", "--width", "32"], tmp_path) == \
        ["cost", "s.usda", "--out", str(tmp_path / "c"), "--width", "16", "--reference-spp", "16"]


def test_readme_shows_a_command_per_use():
    used = {argv[0] for argv in warp_rt_commands(README.read_text())}
    assert used >= {"render", "info", "rays", "lidar", "dataset", "cost"}


@pytest.mark.parametrize("path", [README, *doc_pages()], ids=lambda p: p.name)
def test_every_shown_command_parses(path):
    errors = [f"warp-rt {shlex.join(argv)}: {parse_error(argv)}"
              for argv in warp_rt_commands(path.read_text()) if parse_error(argv)]
    assert errors == []


def run_small_commands(commands: list[list[str]], tmp_path: Path) -> list[str]:
    """Run each command made small; the failures (exit code, or a named output not written)."""
    failures = []
    for n, argv in enumerate(commands):
        out_dir = tmp_path / f"cmd{n}"
        out_dir.mkdir()
        run = small(argv, out_dir)
        proc = run_cli(run, REPO)
        if proc.returncode != 0:
            failures.append(f"warp-rt {shlex.join(run)} -> {proc.returncode}: {proc.stderr.strip()[-600:]}")
            continue
        for i, word in enumerate(run[:-1]):
            if word in OUTPUT_OPTIONS and not Path(run[i + 1]).exists():
                failures.append(f"warp-rt {shlex.join(run)}: wrote no {run[i + 1]}")
    return failures


def too_long_to_run(argv: list[str]) -> bool:
    """A full cost sweep (every knob: minutes) or a command that needs a Ray cluster: parsed, not run."""
    return (argv[0] == "cost" and "--knob" not in argv) or "--ray-address" in argv


@pytest.mark.subprocess
@pytest.mark.slow  # 17-40 s of wall time on the shared 2-core machine (a dozen fresh interpreters)
def test_readme_commands_run_small(tmp_path):
    """Every README command, made small, exits 0 and writes the files it names."""
    commands = warp_rt_commands(README.read_text())
    assert not any(too_long_to_run(argv) for argv in commands), "the README shows only commands the test runs"
    assert run_small_commands(commands, tmp_path) == []


@pytest.mark.subprocess
@pytest.mark.slow  # 14-23 s on the shared 2-core machine
def test_docs_commands_run_small(tmp_path):
    """The docs pages' commands that the README test does not already run, made small, exit 0."""
    seen = {shlex.join(small(argv, tmp_path)) for argv in warp_rt_commands(README.read_text())}
    commands = []
    for page in doc_pages():
        for argv in warp_rt_commands(page.read_text()):
            key = shlex.join(small(argv, tmp_path))
            if key not in seen and not too_long_to_run(argv):
                seen.add(key)
                commands.append(argv)
    assert len(commands) >= 5
    assert run_small_commands(commands, tmp_path) == []


def python_script(text: str) -> str:
    """A page's python blocks as one script (they build on each other), stage paths made absolute."""
    body = "\n".join(fenced_blocks(text, ("python",)))
    return re.sub(r'"((?:stages|examples)/[^"]+)"', lambda m: repr(str(REPO / m.group(1))), body)


@pytest.mark.subprocess
@pytest.mark.parametrize("path", [README, *(p for p in doc_pages() if "```python" in p.read_text())],
                         ids=lambda p: p.relative_to(REPO).as_posix())
def test_python_examples_run(path, tmp_path):
    """The Python examples run as shown (in a fresh interpreter, writing into tmp_path)."""
    script = python_script(path.read_text())
    assert "import warp_rt" in script or "from warp_rt" in script
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
               PYVISTA_OFF_SCREEN="true")
    proc = subprocess.run([sys.executable, "-c", script], check=False, cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    written = re.findall(r'"([\w.]+\.(?:exr|png|ply|vtm))"', script)
    assert all((tmp_path / name).exists() for name in written), written


def test_cli_reference_synopses_name_real_options():
    """Each ``## `warp-rt X``` section's option synopsis lists only options X accepts."""
    from warp_rt.cli.commands import build_parser

    parser = build_parser()
    subparsers = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction").choices
    text = (DOCS / "cli.md").read_text()
    sections = re.split(r"^## `warp-rt (\w+)`\s*$", text, flags=re.MULTILINE)[1:]
    assert len(sections) // 2 == len(subparsers), "a section per command"
    unknown = []
    for name, body in zip(sections[::2], sections[1::2]):
        accepted = set(subparsers[name]._option_string_actions)
        for block in fenced_blocks(body, ("text",)):
            for option in re.findall(r"(?<![\w-])(--?[a-z][a-z0-9-]*)", block):
                if option not in accepted:
                    unknown.append(f"{name} {option}")
    assert unknown == []
