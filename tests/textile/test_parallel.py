"""yarnfit textile --jobs N: the work units made by N processes give the bytes of one process."""

import io

import pytest

from core.cli import main
from core.errors import ParameterError
from core.export import export
from core.formats import write_curves
from core.textile import load_centre_curves, plan_textile, split_plan
from core.textile.parallel import write_units


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, glove_few, cotton1):
    """Three short loops of the glove (72 cm each) and cotton1 with few hairs, as files for the command."""
    root = tmp_path_factory.mktemp("parallel")
    write_curves(root / "three.bcc", glove_few, "bcc")
    params = root / "sparse.json"
    params.write_text(cotton1.replace(hair_density=0.5).model_dump_json())
    return root, str(root / "three.bcc"), str(params)


def run(inputs, fmt, jobs, unit) -> bytes:
    root, curves, params = inputs
    out = root / f"out-{jobs}-{unit}.{fmt}"
    assert main(["textile", curves, params, "-o", str(out), "--format", fmt, "--spacing", "0.25",
                 "--seed", "3", "--scale", "0.5", "-q", "--jobs", str(jobs),
                 "--unit-vertices", str(unit)]) == 0
    return out.read_bytes()


@pytest.mark.parametrize("fmt", ["bcc", "txt", "ply"])
def test_jobs_give_the_bytes_of_one_process(inputs, fmt):
    one = run(inputs, fmt, 1, 10**9)
    assert len(one) > 10_000
    # the three yarns have about 90000 vertices each: 30000-vertex units cut them mid-yarn,
    # 200000-vertex units run from one yarn into the next
    assert run(inputs, fmt, 2, 30_000) == one
    assert run(inputs, fmt, 3, 200_000) == one


def test_units_used_are_split_mid_yarn(inputs, glove_few, cotton1):
    plan = plan_textile(load_centre_curves(inputs[1], 0.25), cotton1.replace(hair_density=0.5),
                        spacing=0.25, seed=3, scale=0.5)
    units = split_plan(plan, 30_000)
    assert len(units) > 3 and any(u.first > 0 for u in units)
    assert any(u.curve_stop - u.curve_start > 1 for u in split_plan(plan, 200_000))


def test_units_must_cover_the_file(tmp_path, glove_few, cotton1):
    plan = plan_textile(glove_few, cotton1.replace(hair_density=0.5), spacing=0.2, seed=1)
    units = split_plan(plan, 2000)
    file = export(plan, "bcc")
    with pytest.raises(ParameterError, match="cover"):
        write_units(tmp_path / "x.bcc", file, units[1:], 2)
    # a path is written in place by the workers, a file object through the caller: the same bytes
    assert write_units(tmp_path / "y.bcc", file, units, 2) == file.size
    buffer = io.BytesIO()
    assert write_units(buffer, file, units, 2) == file.size
    assert buffer.getvalue() == (tmp_path / "y.bcc").read_bytes() == b"".join(file)


def test_bad_jobs_are_one_line_errors(inputs, capsys):
    root, curves, params = inputs
    assert main(["textile", curves, params, "-o", str(root / "z.bcc"), "--jobs", "0"]) == 2
    assert "--jobs must be a positive integer" in capsys.readouterr().err
