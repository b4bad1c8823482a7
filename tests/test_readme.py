"""Every ``sprayplan`` command in the README parses, and the quick ones run as written from
the repository root (on the shipped examples/, with a small search budget added)."""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import pytest

from sprayplan.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
SHARED = ROOT.parent / "shared"  # beside the clone on CI; commands that read it skip without


def readme_commands() -> list[str]:
    """The sprayplan command lines of the README's code blocks (continuations joined,
    comments dropped), in order."""
    out: list[str] = []
    for block in re.findall(r"```[a-z]*\n(.*?)```", README, flags=re.S):
        text = block.replace("\\\n", " ")
        for line in text.splitlines():
            line = line.strip()
            if line.startswith("sprayplan "):
                out.append(line.split("  #")[0].split(" # ")[0].strip())
    return out


COMMANDS = readme_commands()
# parsed only: a server, minutes of solving, batch runs on a Dask cluster (tests/test_batch.py
# runs them), and vehicles to fly (tests/test_live.py)
SLOW = {"serve", "experiment", "batch", "fleet-size", "fly"}
# commands the README shows being refused (file name -> words of the one-line error)
REFUSED = {"chablais3_trees110_l93.csv": "unsafe to fly, not exported"}


def test_the_readme_has_the_commands():
    assert len(COMMANDS) >= 15
    assert any(c.startswith("sprayplan plan examples/") for c in COMMANDS)
    assert any("--write-inputs" in c for c in COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_readme_command_parses(command):
    args = build_parser().parse_args(shlex.split(command)[1:])
    assert callable(args.func)


def _quick(argv: list[str]) -> list[str]:
    """The same command with a small budget (the README's own budget is for a real run)."""
    cmd = argv[0]
    out = list(argv)
    if "--n" in out:  # large fields: the same options on a smaller field
        i = out.index("--n")
        out[i + 1] = str(min(int(out[i + 1]), 120))
    if cmd in ("plan", "demo") and "--write-inputs" not in out:
        for opt in ("--time-limit", "--iterations"):
            if opt in out:
                i = out.index(opt)
                del out[i:i + 2]
        out += ["--iterations", "3", "--no-progress"]
    if cmd == "simulate":
        if "--campaign" in out:
            out[out.index("--campaign") + 1] = "2"
        out += ["--budget", "0.01", "--rounds", "1"]
    return out


def test_readme_commands_run_from_the_repository_root(tmp_path, monkeypatch, capsys):
    work = tmp_path / "repo"
    work.mkdir()
    shutil.copytree(ROOT / "examples", work / "examples")
    shutil.copytree(ROOT / "tests" / "data" / "flights", work / "tests" / "data" / "flights")
    monkeypatch.chdir(work)
    ran = 0
    for command in COMMANDS:
        argv = shlex.split(command)[1:]
        if argv[0] in SLOW or "--scheduler" in argv or "--workers" in argv:  # a server, a cluster
            continue
        if any("../shared" in a for a in argv):
            if not SHARED.is_dir():
                continue
            argv = [a.replace("../shared", str(SHARED)) for a in argv]
        code = main(_quick(argv))
        err = capsys.readouterr().err
        assert "Traceback" not in err
        refused = next((w for f, w in REFUSED.items()
                        if f in command and "--unsafe-trees skip" not in command), None)
        if refused:  # the README says this one is refused, and why
            assert code in (2, 3) and refused in err, f"{command}: exit {code}: {err}"
            continue
        assert code in (0, 1), f"{command}: exit {code}: {err}"  # 1: a simulated loss
        ran += 1
    assert ran >= 12


def test_readme_python_snippet_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert blocks
    monkeypatch.chdir(tmp_path)
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    code = blocks[0].replace("time_limit=10", "time_limit=0.5")
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "plan.json").exists()
