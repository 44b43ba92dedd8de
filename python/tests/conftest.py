"""The fixture of every test: a small campaign run once per test run with the command line
(`jamrheo run`), and the command line itself, to compare each Python call with the command's
output on the same database and files.

The campaign runs twice, into an SQLite file and into a real PostgreSQL server started for the
test run (Debian's `initdb`/`pg_ctl`, or those in `$JAMRHEO_PG_BIN`, as the Rust tests do), and
every test that uses it runs on both.

The binary is `$JAMRHEO_BIN`, else `target/debug/jamrheo` of this repository (built by
`cargo test`, which `.ci/test` runs first)."""

import glob
import json
import os
import shutil
import socket
import subprocess
import tempfile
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
    """`jamrheo ARGS` in the campaign's directory, without a database from the environment;
    with `data`, the data directory (`JAMRHEO_DATA`, which a PostgreSQL database needs)."""

    def __init__(self, cwd: Path, data=None):
        self.cwd = cwd
        self.data = data

    def run(self, *args, check=True):
        env = {k: v for k, v in os.environ.items() if k not in ("JAMRHEO_DB", "JAMRHEO_DATA")}
        env["NO_COLOR"] = "1"
        if self.data is not None:
            env["JAMRHEO_DATA"] = str(self.data)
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


def pg_bin() -> Path:
    """The directory of `initdb` and `pg_ctl`: `$JAMRHEO_PG_BIN`, else Debian's newest."""
    if "JAMRHEO_PG_BIN" in os.environ:
        return Path(os.environ["JAMRHEO_PG_BIN"])
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    if not found:
        pytest.fail(
            "PostgreSQL is not installed: these tests need a real server (initdb, pg_ctl); "
            "install Debian's postgresql package (.ci/deps does) or set JAMRHEO_PG_BIN"
        )
    return Path(found[-1]).parent


def server_command(*args):
    """Runs a server program, or fails the test with its output."""
    out = subprocess.run(list(map(str, args)), capture_output=True, text=True)
    if out.returncode != 0:
        pytest.fail(f"{' '.join(map(str, args))}: {out.stdout}{out.stderr}")


@pytest.fixture(scope="session")
def postgres():
    """A throwaway PostgreSQL server (trust authentication on 127.0.0.1, a free port; run as
    the `postgres` user when the tests run as root, since initdb refuses root, in a directory
    of the system's temporary one, which that user can reach): its URL without a database."""
    bin, root = pg_bin(), Path(tempfile.mkdtemp(prefix="jamrheo-pg-"))
    as_user = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
    if as_user:
        shutil.chown(root, "postgres")
    data = root / "data"
    server_command(*as_user, bin / "initdb", "-D", data, "-U", "postgres", "--auth=trust", "--no-sync")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    options = f"-p {port} -k {root} -c listen_addresses=127.0.0.1 -c fsync=off"
    server_command(*as_user, bin / "pg_ctl", "-D", data, "-l", root / "log", "-o", options, "-w", "start")
    yield f"postgres://postgres@127.0.0.1:{port}"
    subprocess.run([*as_user, bin / "pg_ctl", "-D", data, "-m", "immediate", "-w", "stop"], capture_output=True)
    shutil.rmtree(root, ignore_errors=True)


@pytest.fixture(scope="session", params=["sqlite", "postgres"])
def campaign(request, tmp_path_factory):
    """(directory, database location, Cli) of the campaign `outputs`, run to its end: in an
    SQLite file, or in a database of the test server with its data directory beside."""
    d = tmp_path_factory.mktemp(f"campaign-{request.param}")
    (d / "outputs.toml").write_text(CAMPAIGN)
    if request.param == "sqlite":
        location, cli = d / "j.db", Cli(d)
    else:
        server = request.getfixturevalue("postgres")
        server_command(pg_bin() / "createdb", "-h", "127.0.0.1", "-p", server.rsplit(":", 1)[1], "-U", "postgres",
                       "outputs")
        location, cli = f"{server}/outputs", Cli(d, data=d / "pg.data")
    cli.run("run", "outputs.toml", "--db", location, "--threads", "1")
    return d, location, cli


@pytest.fixture(scope="session")
def db(campaign):
    import jamrheo

    _, location, cli = campaign
    return jamrheo.open(str(location), data=None if cli.data is None else str(cli.data))


@pytest.fixture(scope="session")
def cli(campaign):
    return campaign[2]
