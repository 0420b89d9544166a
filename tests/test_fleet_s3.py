"""`gpsg-viz fleet s3://...` against a real S3 server: moto's, started here on 127.0.0.1 on a
free port and stopped at the end, reached through s3fs as any bucket would be.

The logs in the bucket give the table the same logs on disk give; a key that is not there
and a credential the server refuses are each an error row with its one line; a resume
fetches nothing (the objects' ETags say they are unchanged). Skipped when moto or s3fs is
not installed (`pip install -e '.[test]'` brings both).
"""

from __future__ import annotations

import json
import logging
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, run_cli

moto_server = pytest.importorskip("moto.server", reason="needs moto[server] (the test extras)")
s3fs = pytest.importorskip("s3fs", reason="needs s3fs (the test extras)")
boto3 = pytest.importorskip("boto3", reason="needs boto3 (moto's)")

pytestmark = pytest.mark.timeout(60)  # a server that stops answering fails, not hangs

BUCKET = "fleet"
PREFIX = f"s3://{BUCKET}/drives"
QUICK = ("--outage-every", "20", "--outage-length", "30", "--method", "vd:9", "--method", "hold",
         "--worst", "0")  # fmt: skip
KEY_ID, SECRET = "AKIAFLEETS3TEST", "fleet-s3-secret"


def _simulate(path: Path, seed: int, duration_s: float) -> Path:
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_native_log

    params = DriveParams(seed=seed, duration_s=duration_s, accel_hz=25)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_native_log(path, simulate_drive(params), params)
    return path


@pytest.fixture(scope="module")
def s3(tmp_path_factory):
    """The server's endpoint, with two logs under s3://fleet/drives/ and the same on disk
    (the folder is yielded too); s3fs and boto3 pointed at it through the environment."""
    logging.getLogger("werkzeug").setLevel(logging.ERROR)  # one line per request otherwise
    server = moto_server.ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    endpoint = f"http://{host}:{port}"
    folder = tmp_path_factory.mktemp("s3drives")
    with pytest.MonkeyPatch.context() as env:
        env.setenv("AWS_ENDPOINT_URL", endpoint)
        env.setenv("AWS_ACCESS_KEY_ID", KEY_ID)
        env.setenv("AWS_SECRET_ACCESS_KEY", SECRET)
        env.setenv("AWS_DEFAULT_REGION", "us-east-1")
        env.setenv("AWS_MAX_ATTEMPTS", "2")  # a refusal is not worth retrying
        for name in ("AWS_PROFILE", "AWS_SESSION_TOKEN", "AWS_CONFIG_FILE"):
            env.delenv(name, raising=False)
        client = boto3.client("s3")
        client.create_bucket(Bucket=BUCKET)
        for seed, name in ((1, "a.log"), (2, "b.log")):
            path = _simulate(folder / name, seed, 80.0 + 10 * seed)
            client.upload_file(str(path), BUCKET, f"drives/{name}")
        s3fs.S3FileSystem.clear_instance_cache()
        try:
            yield {"endpoint": endpoint, "folder": folder}
        finally:
            s3fs.S3FileSystem.clear_instance_cache()
            server.stop()


@pytest.fixture(scope="module")
def expected_csv(s3, tmp_path_factory) -> str:
    """The table of the same logs on disk, their paths written as the bucket's URLs."""
    local = _run(tmp_path_factory.mktemp("local"), "o", str(s3["folder"]))
    return (local / "fleet.csv").read_text().replace(str(s3["folder"]), PREFIX)


def _run(tmp_path: Path, name: str, *inputs: str, code: int = 0) -> Path:
    out = tmp_path / name
    result = run_cli("fleet", *inputs, "--out", out, *QUICK, "--workers", "0")
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    return out


def _tasks(out: Path) -> dict:
    return json.loads((out / "run.json").read_text())["tasks"]


def test_logs_in_a_bucket_give_the_table_the_same_logs_on_disk_give(expected_csv, tmp_path):
    missing = f"{PREFIX}/missing.log"
    remote = _run(tmp_path, "s3", f"{PREFIX}/", missing)
    lines = (remote / "fleet.csv").read_text().splitlines()
    missing_rows = [line for line in lines if line.startswith(f'"{missing}"')]
    assert "\n".join(line for line in lines if line not in missing_rows) + "\n" == expected_csv
    (row,) = missing_rows
    assert f'"error","{missing}: cannot fetch: no such file"' in row
    assert _tasks(remote)["scored"] == 2

    again = _run(tmp_path, "s3", f"{PREFIX}/", missing)  # the same command: a resume
    tasks = _tasks(again)
    assert (tasks["reused"], tasks["scored"], tasks["hashed"]) == (2, 0, 0)  # nothing fetched
    assert (again / "fleet.csv").read_text().splitlines() == lines


def test_a_local_cluster_fetches_from_the_bucket_too(expected_csv, tmp_path):
    """Through the command as a process, on 2 workers: each fetches its own log."""
    out = tmp_path / "o"
    done = subprocess.run(
        [sys.executable, "-m", "gpsg_viz", "fleet", f"{PREFIX}/", "--out", str(out), *QUICK,
         "--workers", "2"],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (out / "fleet.csv").read_text() == expected_csv
    assert json.loads((out / "run.json").read_text())["engine"]["workers"] == 2


def test_a_refused_credential_is_an_error_row_with_its_one_line(s3, tmp_path, monkeypatch):
    from moto import settings
    from moto.core.authorization import ActionAuthenticatorMixin

    # from now on the server checks every request's key against its IAM users: it has none
    monkeypatch.setattr(settings, "INITIAL_NO_AUTH_ACTION_COUNT", 0)
    monkeypatch.setattr(ActionAuthenticatorMixin, "request_count", 0)
    s3fs.S3FileSystem.clear_instance_cache()
    try:
        source = f"{PREFIX}/a.log"
        out = tmp_path / "o"
        result = run_cli("fleet", source, "--out", out, *QUICK, "--workers", "0")
    finally:
        s3fs.S3FileSystem.clear_instance_cache()
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    assert result.stderr.strip().splitlines()[-1].startswith("gpsg-viz: error: no log could be")
    lines = (out / "fleet.csv").read_text().splitlines()
    assert len(lines) == 2  # the header and the log's one row
    assert f'"error","{source}: cannot fetch: access refused (Forbidden)"' in lines[1]
