"""The command-line parser: built without numerical code, naming the formats the library has."""

import subprocess
import sys

from core import formats
from core.cli import build_parser
from core.cli.output import FORMAT_CHOICES


def test_format_choices_are_the_librarys_formats():
    assert FORMAT_CHOICES == formats.FORMATS


def test_parser_builds_without_numerical_or_web_code():
    code = ("import sys; from core.cli import build_parser; build_parser(); "
            "print(' '.join(m for m in ('numpy', 'numba', 'scipy', 'pydantic', 'sqlalchemy', "
            "'fastapi', 'celery', 'core.model', 'core.fit') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_core_command_leaves_out_plugins_and_help_lists_them():
    full = build_parser().format_help()
    assert "serve" in full and "apikey" in full
    core_only = build_parser(["generate", "--help"])
    assert "serve" not in core_only.format_help()
    assert "generate" in core_only.format_help()
    assert "serve" in build_parser(["-h", "generate"]).format_help()
