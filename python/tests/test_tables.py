"""Every table of `jamrheo.open(db)` against the command line's JSON of the same query, value
by value: floats exactly (the command prints them in shortest round-trip form), integers and
text as printed, a JSON null as a missing value (NaN, None or pandas.NA)."""

import math

import pandas as pd
import pytest

import jamrheo


def assert_same(frame: pd.DataFrame, rows: list):
    assert len(rows) > 0
    # JSON objects list their keys sorted; the columns' order is the CSV header's (below)
    assert sorted(frame.columns) == sorted(rows[0].keys())
    assert len(frame) == len(rows)
    for i, row in enumerate(rows):
        for column, expected in row.items():
            got = frame[column].iloc[i]
            where = f"row {i} column {column}: {got!r} != {expected!r}"
            if expected is None:
                assert got is None or pd.isna(got), where
            elif isinstance(expected, bool):
                raise AssertionError(f"unexpected bool in {where}")
            elif isinstance(expected, float):
                assert isinstance(got, float) and not math.isnan(got), where
                assert got == expected, where
            elif isinstance(expected, int):
                assert not isinstance(got, float) and int(got) == expected, where
            else:
                assert got == expected, where


def selection_args(protocol=None, where=None):
    args = ["--campaign", "outputs"]
    if protocol:
        args += ["--protocol", protocol]
    if where:
        args += ["--where", where]
    return args


SELECTIONS = [
    # (Python keywords, the command line's --protocol and --where)
    ({}, None, None),
    ({"protocol": "step"}, "step", None),
    ({"protocol": "step", "dphi": 3e-2}, "step", "dphi=3e-2"),
    ({"where": "dphi=1e-2,gamma=1e-3"}, None, "dphi=1e-2,gamma=1e-3"),
    ({"protocol": "aqs", "seed": 4}, "aqs", "seed=4"),
]


@pytest.mark.parametrize("what", ["moduli", "curves", "fits"])
@pytest.mark.parametrize("keywords,protocol,where", SELECTIONS)
def test_query_tables_are_the_command_lines(db, cli, campaign, what, keywords, protocol, where):
    _, path, _ = campaign
    out = cli.run("query", what, "--db", path, *selection_args(protocol, where), "--format", "json", check=False)
    if out.returncode != 0:
        # the command refuses (no job or no fit at the point): so does Python, with its message
        with pytest.raises(jamrheo.Error) as e:
            getattr(db, what)("outputs", **keywords)
        assert str(e.value) == out.stderr.strip()[len("error: "):]
        return
    import json

    rows = json.loads(out.stdout)
    frame = getattr(db, what)("outputs", **keywords)
    header = cli.run("query", what, "--db", path, *selection_args(protocol, where), "--format", "csv").stdout
    assert ",".join(frame.columns) == header.splitlines()[0]
    if not rows:
        assert len(frame) == 0
        return
    assert_same(frame, rows)


def test_the_fits_exist(db):
    fits = db.fits("outputs")
    assert len(fits) > 0
    assert {"beta_g"} & set(fits.parameter) or len(set(fits.quantity)) > 1


@pytest.mark.parametrize("per_seed", [False, True])
def test_export_is_the_command_lines(db, cli, campaign, per_seed):
    _, path, _ = campaign
    base = ["export", "--db", path, "--campaign", "outputs"] + (["--per-seed"] if per_seed else [])
    import io
    import json

    expected = json.loads(cli.run(*base, "--format", "json").stdout)
    frame = db.export("outputs", per_seed=per_seed)
    assert_same(frame, expected["rows"])
    meta = dict(frame.attrs["metadata"])
    want = dict(expected["metadata"])
    assert meta.pop("exported_at") and want.pop("exported_at")
    assert meta == want
    # the plain CSV the command writes holds the same columns and numbers
    csv = pd.read_csv(io.StringIO(cli.run(*base).stdout))
    assert list(csv.columns) == list(frame.columns)
    for c in ("mean", "se", "value", "dphi", "gamma"):
        if c in csv:
            pd.testing.assert_series_equal(csv[c].astype(float), frame[c].astype(float), check_exact=True)


@pytest.mark.parametrize("keywords,protocol,where", SELECTIONS)
def test_jobs_are_what_find_and_status_show(db, cli, campaign, keywords, protocol, where):
    _, path, _ = campaign
    jobs = db.jobs("outputs", **keywords)
    found = cli.run("find", "--db", path, *selection_args(protocol, where)).stdout.splitlines()
    assert jobs[jobs.state == "succeeded"].result_file.tolist() == found
    if not keywords:
        status = cli.json("status", "--db", path, "--campaign", "outputs")
        counts = jobs.groupby(["protocol", "state"]).size()
        for kind, states in status["kinds"].items():
            for state, n in states.items():
                assert counts.get((kind, state), 0) == n, (kind, state)
        assert len(jobs) == sum(sum(s.values()) for s in status["kinds"].values())
    assert set(jobs.columns) == {"protocol", "seed", "dphi", "omega", "gamma", "state", "result_file"}


def test_errors_are_the_command_lines(campaign, cli, db, tmp_path):
    d, path, _ = campaign
    missing = tmp_path / "none" / "missing.db"
    with pytest.raises(jamrheo.Error) as e:
        jamrheo.open(str(missing))
    assert str(e.value) == cli.error("query", "moduli", "--db", missing, "--campaign", "outputs")
    with pytest.raises(jamrheo.Error) as e:
        db.moduli("outputs", where="colour=red")
    assert str(e.value) == cli.error("query", "moduli", "--db", path, "--campaign", "outputs", "--where", "colour=red")
    with pytest.raises(jamrheo.Error) as e:
        db.moduli("outputs", protocol="shear")
    assert str(e.value) == cli.error("query", "moduli", "--db", path, "--campaign", "outputs", "--protocol", "shear")
    with pytest.raises(jamrheo.Error) as e:
        db.curves("outputs", dphi=0.25)
    assert str(e.value) == cli.error("query", "curves", "--db", path, "--campaign", "outputs", "--where", "dphi=0.25")
    with pytest.raises(jamrheo.Error) as e:
        db.moduli("outputs", dphi=float("nan"))
    assert str(e.value) == cli.error("query", "moduli", "--db", path, "--campaign", "outputs", "--where", "dphi=nan")
