"""The documentation: references that resolve, a README that stays short and whose commands work.

* Every reference to a document (a name ending in ``.md``, the bare word
  README, a Markdown link or picture) in the code and the docs names a file
  of the repository: relative to the referring file, to the repository root,
  or, for a bare file name, anywhere in the tree.
* README.md is at most 10 KB.
* Every command of the README's fenced code blocks runs as written, in a
  fresh folder: the ``yarnfit`` lines in order (later ones read what earlier
  ones wrote), the Python block, and the ``curl`` lines against a real
  ``yarnfit serve`` on the embedded default. The one rewrite: the service
  listens on a free port rather than 8000, so that test runs can share a
  machine. ``./run.sh`` lines (which set up a venv or run this very suite)
  are checked to name a command run.sh has.
* Every ``yarnfit`` command line in a fenced block of the README or of
  ``docs/`` (not a synopsis with ``[optional]`` parts) is accepted by the
  command-line parser as written, and the examples of docs/cli.md run as
  written, but for the long ones (:data:`CLI_MD_NOT_RUN`).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
README_MAX_BYTES = 10 * 1024
BIN = Path(sys.executable).parent

SKIP_DIRS = {".git", ".venv", "node_modules", "__pycache__", ".pytest_cache", ".ruff_cache"}
TEXT_SUFFIXES = {".py", ".md", ".toml", ".yml", ".yaml", ".sh", ".ini", ".js", ".html", ".css",
                 ".mako", ".cfg", ".txt"}
#: A document named in text: a path or file name ending in .md, or the bare word README.
DOC_NAME = re.compile(r"(?<![\w/.:-])((?:[\w.-]+/)*[\w.-]+\.md|README)(?![\w/-])")
#: The target of a Markdown link or picture.
MD_LINK = re.compile(r"\]\(([^)\s]+)\)")


def _files() -> list[Path]:
    out = []
    for dirpath, dirnames, filenames in os.walk(ROOT):
        dirnames[:] = [d for d in dirnames if d not in SKIP_DIRS]
        here = Path(dirpath)
        data = ROOT / "tests" / "data" in (here, *here.parents)
        for name in filenames:
            path = here / name
            if data:  # data files are not text to read; their notes are
                if path.suffix == ".md":
                    out.append(path)
            elif path.suffix in TEXT_SUFFIXES or name in ("Dockerfile", "run") or name.startswith("."):
                out.append(path)
    return out


def _resolves(ref: str, source: Path, basenames: set[str]) -> bool:
    ref = ref.split("#", 1)[0]
    if not ref:
        return True  # a link to a heading of the same page
    if ref == "README":
        ref = "README.md"
    if "/" not in ref and ref in basenames:
        return True
    return (source.parent / ref).exists() or (ROOT / ref).exists()


def unresolved_references() -> list[str]:
    files = _files()
    basenames = {p.name for p in files} | {p.name for p in ROOT.rglob("*") if ".git" not in p.parts}
    bad = []
    for path in files:
        if path == Path(__file__).resolve():
            continue  # its own examples of broken references
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        refs = set(DOC_NAME.findall(text))
        if path.suffix == ".md":
            refs |= {r for r in MD_LINK.findall(text) if not re.match(r"[a-z]+:", r)}
        for ref in sorted(refs):
            if not _resolves(ref, path, basenames):
                bad.append(f"{path.relative_to(ROOT)}: {ref}")
    return bad


def test_every_document_reference_names_a_file():
    assert unresolved_references() == []


def test_the_reference_check_catches_a_missing_document(tmp_path):
    source = ROOT / "core" / "model.py"
    assert not _resolves("NOWHERE.md", source, {"README.md"})
    assert not _resolves("docs/nowhere.md", source, set())
    assert _resolves("docs/model.md", source, set())
    assert _resolves("README", source, {"README.md"})
    assert DOC_NAME.findall("see MODEL.md, docs/x.md and the README; not http://a/b.md") == [
        "MODEL.md", "docs/x.md", "README"]


def test_readme_is_short():
    assert README.stat().st_size <= README_MAX_BYTES


def readme_blocks(doc: Path = README) -> list[tuple[str, list[str]]]:
    """(language, commands) per fenced block of ``doc``; continued lines joined, comments dropped."""
    blocks = []
    for lang, body in re.findall(r"^```(\w*)\n(.*?)^```", doc.read_text(), re.M | re.S):
        if lang == "python":
            blocks.append((lang, [body]))
            continue
        lines = body.replace("\\\n", " ").splitlines()
        commands = [shlex.join(shlex.split(line, comments=True)) for line in lines]
        blocks.append((lang, [c for c in commands if c]))
    return blocks


def _commands(first_word: str, doc: Path = README) -> list[str]:
    return [c for lang, cmds in readme_blocks(doc) if lang == "sh" for c in cmds
            if c.split()[0] == first_word]


#: A ``yarnfit`` call inside a shell line, up to a pipe, a closing ``)`` or the line's end.
YARNFIT_CALL = re.compile(r"(?:^|[\s(])yarnfit\s+([^|)]*)")
DOCS = (README, *sorted((ROOT / "docs").glob("*.md")))


def documented_yarnfit_calls() -> list[tuple[str, list[str]]]:
    """(document, argv) of every ``yarnfit`` call in the shell blocks of the README and docs/."""
    calls = []
    for doc in DOCS:
        for lang, body in re.findall(r"^```(\w*)\n(.*?)^```", doc.read_text(), re.M | re.S):
            if lang not in ("", "sh", "bash"):
                continue
            for line in body.replace("\\\n", " ").splitlines():
                for args in YARNFIT_CALL.findall(line):
                    if "[" not in args:  # a synopsis, not a command
                        calls.append((doc.name, shlex.split(args, comments=True)))
    return calls


def _parse_error(argv: list[str]) -> str | None:
    """What the ``yarnfit`` parser says against ``argv`` (None when it accepts it)."""
    import contextlib
    import io

    from core.cli import build_parser

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            build_parser(argv).parse_args(argv)
        except SystemExit as exc:
            return err.getvalue().strip() if exc.code else None
    return None


def _env(home: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "REDIS_URL", "BROKER_URL")}
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env["YARNFIT_HOME"] = str(home)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


def _run(command: str, cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    out = subprocess.run(["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, f"{command}\n{out.stderr}"
    return out


def test_readme_run_sh_commands_exist():
    commands = _commands("./run.sh")
    assert commands
    script = (ROOT / "run.sh").read_text()
    for command in commands:
        assert f"\n    {command.split()[1]})" in script, command


def test_readme_cli_and_python_blocks_run(tmp_path):
    env = _env(tmp_path / "home")
    commands = _commands("yarnfit")
    assert len(commands) >= 5
    for command in commands:
        _run(command, tmp_path, env)
    assert (tmp_path / "fitted.json").is_file() and (tmp_path / "fitted.bcc").stat().st_size > 64
    python = [cmds[0] for lang, cmds in readme_blocks() if lang == "python"]
    assert python
    for body in python:
        subprocess.run([sys.executable, "-c", body], cwd=tmp_path, env=env, check=True, timeout=300)


def test_every_documented_yarnfit_command_parses():
    calls = documented_yarnfit_calls()
    assert {doc for doc, _ in calls} >= {"README.md", "cli.md", "renders.md", "service.md"}
    bad = [f"{doc}: yarnfit {shlex.join(argv)}: {_parse_error(argv)}" for doc, argv in calls
           if _parse_error(argv) is not None]
    assert bad == []


def test_the_parse_check_catches_a_stale_command():
    assert _parse_error(["generate", "cotton1", "--lenght", "1", "-o", "x.bcc"])
    assert _parse_error(["frobnicate"])
    assert _parse_error(["generate", "cotton1", "--length", "1", "-o", "x.bcc"]) is None


#: docs/cli.md examples too long for a test (each has a run of its own elsewhere: the textile
#: and render tests, and the README's curl test runs ``yarnfit serve``).
CLI_MD_NOT_RUN = ("textile", "render", "serve")


def test_cli_md_examples_run(tmp_path):
    env = _env(tmp_path / "home")
    (tmp_path / "tests").symlink_to(ROOT / "tests")  # the examples read tests/data/
    commands = _commands("yarnfit", ROOT / "docs" / "cli.md")
    assert {c.split()[1] for c in commands} >= {"presets", "generate", "degrade", "fit", *CLI_MD_NOT_RUN}
    for command in commands:
        if command.split()[1] not in CLI_MD_NOT_RUN:
            _run(command, tmp_path, env)
    assert json.loads((tmp_path / "report.json").read_text())["params"]["plies"] >= 2
    assert any((tmp_path / "plots").glob("*.png"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def service(tmp_path):
    env = _env(tmp_path / "home")
    port = _free_port()
    proc = subprocess.Popen([str(BIN / "yarnfit"), "serve", "--port", str(port)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        line = proc.stdout.readline()  # the URL, printed once the API answers
        assert f":{port}" in line, proc.stderr.read() if proc.poll() is not None else line
        yield port, env
    finally:
        proc.terminate()
        proc.wait(timeout=60)


def _answer(command: str, cwd: Path, env: dict[str, str], wait_s: float = 60.0):
    """Run ``command`` until it succeeds (the health check answers 503 until the worker is up)."""
    deadline = time.monotonic() + wait_s
    while True:
        out = subprocess.run(["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True,
                             timeout=120)
        if out.returncode == 0 or time.monotonic() > deadline:
            assert out.returncode == 0, f"{command}\n{out.stderr}"
            return out
        time.sleep(0.5)


def test_readme_curl_commands_answer(service, tmp_path):
    port, env = service
    commands = _commands("curl")
    assert commands
    for command in commands:
        assert "localhost:8000" in command
        out = _answer(command.replace("localhost:8000", f"127.0.0.1:{port}") + " --fail", tmp_path, env)
        assert '"error"' not in out.stdout
    assert (tmp_path / "cotton1.bcc").stat().st_size > 64  # more than a BCC header
