"""The fixture of every test: a small campaign run once per test run with the command line
(`jamrheo run`), and the command line itself, to compare each Python call with the command's
output on the same database and files.

The binary is `$JAMRHEO_BIN`, else `target/debug/jamrheo` of this repository (built by
`cargo test`, which `.ci/test` runs first)."""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("JAMRHEO_BIN", str(ROOT / "target" / "debug" / "jamrheo"))

# libhdf5 flock()s the files it opens; the tests run the binary beside files this process has
# read (see .ci/test)
os.environ["HDF5_USE_FILE_LOCKING"] = "FALSE"

# the campaign of tests/campaign_outputs.rs (aqs, step and modes on 2 seeds at N = 32), with a
# second δφ so that the fits across δφ exist too
CAMPAIGN = """
version = 1
name = "outputs"
n = 32
seeds = { count = 2, base = 3 }

[aqs]
dphi = [1e-2]
gamma_max = 1e-3
points_per_decade = 5

[step]
dphi = [1e-2, 3e-2]
gamma = [1e-3]
t_max = 3e3
steps_per_advance = 1000

[modes]
dphi = [1e-2]
gamma = [1e-3]
"""


class Cli:
    """`jamrheo ARGS` in the campaign's directory, without a database from the environment."""

    def __init__(self, cwd: Path):
        self.cwd = cwd

    def run(self, *args, check=True):
        env = {k: v for k, v in os.environ.items() if k not in ("JAMRHEO_DB", "JAMRHEO_DATA")}
        env["NO_COLOR"] = "1"
        out = subprocess.run([BIN, *map(str, args)], cwd=self.cwd, env=env, capture_output=True, text=True)
        if check and out.returncode != 0:
            raise AssertionError(f"jamrheo {' '.join(map(str, args))} failed: {out.stderr}")
        return out

    def json(self, *args):
        return json.loads(self.run(*args, "--format", "json").stdout)

    def error(self, *args) -> str:
        """The message of a failing command, without its `error: `."""
        out = self.run(*args, check=False)
        assert out.returncode != 0, out.stdout
        line = out.stderr.strip().splitlines()[-1]
        assert line.startswith("error: "), out.stderr
        return line[len("error: "):]


@pytest.fixture(scope="session")
def campaign(tmp_path_factory):
    """(directory, database path, Cli) of the campaign `outputs`, run to its end."""
    d = tmp_path_factory.mktemp("campaign")
    (d / "outputs.toml").write_text(CAMPAIGN)
    cli = Cli(d)
    cli.run("run", "outputs.toml", "--db", "j.db", "--threads", "1")
    return d, d / "j.db", cli


@pytest.fixture(scope="session")
def db(campaign):
    import jamrheo

    return jamrheo.open(str(campaign[1]))


@pytest.fixture(scope="session")
def cli(campaign):
    return campaign[2]
