"""`replay --export OUT.mcap`: read back with the mcap reader, the same series as the CSV."""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow.csv as pacsv
import pytest
from conftest import SAMPLE, run_cli

mcap_reader = pytest.importorskip("mcap.reader")

ARGS = ("--outage", "74:104", "--method", "kf", "--method", "vd:9", "--method", "hold")
CONSTANTS = ("forward_x", "forward_y", "forward_z", "bias_counts", "bias_sigma_counts", "gps_lag_s")


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict:
    """The sample exported twice with the same options: as CSV and as MCAP."""
    folder = tmp_path_factory.mktemp("mcap")
    paths = {}
    for suffix in ("csv", "mcap"):
        paths[suffix] = folder / f"epochs.{suffix}"
        done = run_cli("replay", SAMPLE, *ARGS, "--export", paths[suffix], "-q")
        assert done.exit_code == 0, done.output
    return paths


def read_mcap(path) -> dict:
    """Topics -> {schema, encoding, messages: [(log_time_ns, publish_time_ns, dict)]}, and
    the metadata records by name."""
    topics: dict[str, dict] = {}
    with open(path, "rb") as handle:
        reader = mcap_reader.make_reader(handle)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            topic = topics.setdefault(
                channel.topic,
                {
                    "schema": json.loads(schema.data),
                    "schema_encoding": schema.encoding,
                    "encoding": channel.message_encoding,
                    "messages": [],
                },
            )
            topic["messages"].append(
                (message.log_time, message.publish_time, json.loads(message.data))
            )
        metadata = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
    return {"topics": topics, "metadata": metadata}


def test_the_messages_are_the_csv_export_values(exported):
    table = pacsv.read_csv(exported["csv"])
    found = read_mcap(exported["mcap"])["topics"]
    times_s = table.column("time_s").to_numpy()
    epoch_of_ns = {round(t * 1e9): k for k, t in enumerate(times_s)}
    rebuilt: dict[str, np.ndarray] = {}
    for topic in found.values():
        assert topic["encoding"] == "json" and topic["schema_encoding"] == "jsonschema"
        fields = topic["schema"]["properties"]
        for field in fields:
            column = fields[field]["description"].rsplit(" ", 1)[1]
            rebuilt.setdefault(column, np.full(table.num_rows, np.nan))
        for log_time, publish_time, message in topic["messages"]:
            assert log_time == publish_time
            epoch = epoch_of_ns[log_time]
            for field, value in message.items():
                kind = fields[field]["type"]
                assert isinstance(value, int) if kind == "integer" else math.isfinite(value)
                column = fields[field]["description"].rsplit(" ", 1)[1]
                rebuilt[column][epoch] = value
    assert sorted(rebuilt) == sorted(table.column_names)
    for column in table.column_names:
        values = np.asarray(table.column(column).to_numpy(zero_copy_only=False), dtype=float)
        if column in CONSTANTS:  # one message, at the first epoch
            assert len(set(values)) == 1 and rebuilt[column][0] == values[0], column
            continue
        np.testing.assert_array_equal(rebuilt[column], values, err_msg=column)
    assert np.isfinite(rebuilt["vd9_kmh"]).sum() > 100  # the comparison saw real values


def test_the_topics_are_the_series_by_entity(exported):
    found = read_mcap(exported["mcap"])
    topics = found["topics"]
    for name in ("/gps/speed", "/accel/forward", "/epoch", "/calibration"):
        assert name in topics, sorted(topics)
    for method in ("sensor", "kf", "vd9", "hold"):
        assert f"/method/{method}/speed" in topics
        assert f"/method/{method}/events" in topics
    assert "/method/kf/state" in topics and "/method/vd9/state" not in topics
    assert set(topics["/gps/speed"]["schema"]["properties"]) == {
        "seen_kmh",
        "withheld_kmh",
        "reported_kmh",
    }
    withheld = [m for _, _, m in topics["/gps/speed"]["messages"] if "withheld_kmh" in m]
    assert 0 < len(withheld) < len(topics["/gps/speed"]["messages"])  # only in the outage
    assert len(topics["/calibration"]["messages"]) == 1
    metadata = json.loads(found["metadata"]["gpsg_viz"]["json"])
    assert metadata["forward"]["label"] == "+x" and "config" in metadata


def test_the_log_times_are_the_epochs_seconds_in_nanoseconds(exported):
    table = pacsv.read_csv(exported["csv"])
    times = [t for t, _, _ in read_mcap(exported["mcap"])["topics"]["/epoch"]["messages"]]
    expected = [round(t * 1e9) for t in table.column("time_s").to_pylist()]
    assert times == expected


def test_a_name_of_no_known_export_is_a_usage_error_of_one_line(tmp_path):
    done = run_cli("replay", SAMPLE, "--export", tmp_path / "epochs.mcapx")
    assert done.exit_code == 2
    assert "OUT.mcap" in done.stderr
    assert not (tmp_path / "epochs.mcapx").exists()
