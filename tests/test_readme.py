"""The README as a first-time user meets it: its Python blocks pasted into a Python prompt in an
empty folder, its commands as the `tissue` parser reads them, and the set-up scripts it starts
with (quiet, their output in a log)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conftest import ENV, ROOT
from tissue.cli import build_parser

README = (ROOT / "README.md").read_text()


def blocks(language: str) -> list[str]:
    """The README's fenced code blocks in ``language``, as printed."""
    return re.findall(rf"^```{language}\n(.*?)^```$", README, flags=re.S | re.M)


#: A Python prompt fed the block line by line, as a paste is: each expression's value printed
#: by the display hook, the first exception ends it with status 1.
PROMPT = textwrap.dedent("""
    import code, sys
    console = code.InteractiveConsole()
    def fail(*exc):
        sys.__excepthook__(*exc)
        sys.exit(1)
    console.showtraceback = lambda: fail(*sys.exc_info())
    console.showsyntaxerror = lambda filename=None, **kw: fail(*sys.exc_info())
    for line in sys.stdin.read().splitlines():
        console.push(line)
    console.push("")
""")


def test_readme_python_block_runs_as_pasted_into_an_empty_folder(tmp_path):
    """Every name is defined before it is used, set_num_threads comes before the first
    simulation (so it works on any machine, not only where the pool happens to have 2 threads),
    relax's result prints with its names, and every file lands under results/ (ignored by git)."""
    (code,) = blocks("python")
    env = {**ENV, "RAYON_NUM_THREADS": ""}  # the block sizes the pool itself
    p = subprocess.run(
        [sys.executable, "-c", PROMPT], input=code, capture_output=True, text=True, cwd=tmp_path, timeout=600, env=env
    )
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Relaxation(iterations=" in p.stdout and "residual=" in p.stdout
    # No result a user reads is a bare tuple of numbers such as "(1083, 9.93e-09)".
    assert not re.search(r"^\(\d+, [-+.\de]+\)$", p.stdout, flags=re.M)
    written = {q.relative_to(tmp_path).parts[0] for q in tmp_path.rglob("*")}
    assert written == {"results"}, written
    assert (tmp_path / "results" / "mine" / "summary.json").exists()


def test_readme_python_block_sets_threads_first():
    (code,) = blocks("python")
    lines = [ln.split("#")[0].strip() for ln in code.splitlines()]
    lines = [ln for ln in lines if ln]
    first_call = next(i for i, ln in enumerate(lines) if not ln.startswith("import"))
    assert lines[first_call].startswith("tissue.set_num_threads(")


def commands() -> list[list[str]]:
    """The commands of the README's bash blocks, comments off."""
    out = []
    for block in blocks("bash"):
        for line in block.splitlines():
            words = shlex.split(line, comments=True)
            if words:
                out.append(words)
    return out


def test_readme_commands_name_what_exists():
    """Each command of the README's bash blocks is a script of the repository or a `tissue`
    command line that the parser accepts as printed (running them is the main job and the test
    suite themselves, minutes each: scripts/main.sh, scripts/test.sh)."""
    seen = set()
    for words in commands():
        prog = Path(words[0]).name
        seen.add(prog if prog != "bash" else words[1])
        if prog == "bash":
            assert (ROOT / words[1]).is_file(), words
        elif prog == "tissue":
            try:
                build_parser().parse_args(words[1:])
            except SystemExit as exc:  # argparse's way of refusing
                pytest.fail(f"the README's `{' '.join(words)}` does not parse (exit {exc.code})")
        else:
            assert prog == "paraview", words  # the one program of another project
    assert {"scripts/main.sh", "scripts/test.sh", "tissue"} <= seen


def test_readme_options_of_tissue_stretch_exist():
    """The options the README lists for `tissue stretch --help` are its options."""
    listed = re.search(r"`tissue stretch --help` lists every option \(`(.*?)`\)", README, flags=re.S)
    assert listed
    options = set(re.findall(r"--[a-z][a-z0-9-]*", listed.group(1)))
    parser = build_parser()
    stretch = parser._subparsers._group_actions[0].choices["stretch"]  # noqa: SLF001
    known = {o for a in stretch._actions for o in a.option_strings}
    assert options and options <= known, options - known


# --------------------------------------------------------------------------- set-up


def fake_project(tmp_path: Path, fail: bool = False) -> Path:
    """A copy of the set-up scripts beside a fake .venv whose python and maturin print what pip
    and cargo print (hundreds of lines), so the scripts' own behaviour runs in milliseconds."""
    (tmp_path / "scripts").mkdir()
    for name in ("setup.sh", "cargo-env.sh"):
        (tmp_path / "scripts" / name).write_text((ROOT / "scripts" / name).read_text())
    (tmp_path / "pyproject.toml").write_text((ROOT / "pyproject.toml").read_text())
    bin_ = tmp_path / ".venv" / "bin"
    bin_.mkdir(parents=True)
    python = bin_ / "python"
    python.write_text(
        f'#!/bin/sh\ncase "$*" in *"__version__"*) echo 0.1.0 ;; *) exec "{sys.executable}" "$@" ;; esac\n'
    )
    maturin = bin_ / "maturin"
    maturin.write_text(
        "#!/bin/sh\n"
        'echo "maturin $*"\n'
        'i=0; while [ $i -lt 250 ]; do echo "Collecting package-$i"; i=$((i+1)); done\n'
        "echo '   Compiling tissue-py v0.1.0'\n" + ("echo 'error: linking failed' >&2; exit 101\n" if fail else "")
    )
    for f in (python, maturin):
        f.chmod(0o755)
    return tmp_path


def run_setup(root: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYO3_", "VIRTUAL_ENV"))}
    # The fake python is this test's interpreter, with its path: it imports tissue and maturin.
    env["PYTHONPATH"] = os.pathsep.join(sys.path)
    return subprocess.run(
        ["bash", str(root / "scripts" / "setup.sh"), *args], capture_output=True, text=True, env=env, timeout=120
    )


def test_setup_prints_one_line_and_logs_the_rest(tmp_path):
    root = fake_project(tmp_path)
    p = run_setup(root)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith("setup: tissue 0.1.0 in .venv, extension built"), p.stdout
    assert p.stderr == ""
    log = (root / ".venv" / "setup.log").read_text()
    assert log.count("Collecting package-") == 250 and "--skip-install" not in log
    # -v shows everything as it comes; with pyproject.toml unchanged, pip is not asked again.
    p = run_setup(root, "-v")
    assert p.returncode == 0 and p.stdout.count("Collecting package-") == 250
    assert "maturin develop --release --extras dev --skip-install" in p.stdout


def test_setup_failure_says_where_and_shows_the_end_of_the_log(tmp_path):
    p = run_setup(fake_project(tmp_path, fail=True))
    assert p.returncode == 1
    assert "setup failed: maturin could not build or install the extension" in p.stderr
    assert "error: linking failed" in p.stderr and p.stderr.count("\n") < 40
    assert p.stdout == ""


def test_cargo_in_the_test_command_builds_in_the_extensions_environment():
    """scripts/test.sh gives cargo the environment maturin builds the extension in (else the
    next set-up rebuilds pyo3 and the extension, 46 s, though nothing changed)."""
    test_sh = (ROOT / "scripts" / "test.sh").read_text()
    setup_sh = (ROOT / "scripts" / "setup.sh").read_text()
    assert "source scripts/cargo-env.sh" in test_sh and "source scripts/cargo-env.sh" in setup_sh
    first_cargo = min(i for i, ln in enumerate(test_sh.splitlines()) if ln.startswith("cargo "))
    assert any("source scripts/cargo-env.sh" in ln for ln in test_sh.splitlines()[:first_cargo])


def test_main_job_writes_frames_to_the_rupture_for_the_movie():
    """`tissue animate results/stretch` after the main job shows the whole run (its frames, the
    last at the rupture), not six snapshots that end at stretch 2.1."""
    main_sh = (ROOT / "scripts" / "main.sh").read_text()
    assert re.search(r"tissue stretch .*--frames-every 0\.02", main_sh)
