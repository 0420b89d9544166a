"""`replay --export`: the per-epoch table read back equals the replay made in-process."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from conftest import SAMPLE, run_cli

from gpsg_viz.config import ReplayConfig, parse_method, parse_outage
from gpsg_viz.errors import UsageError
from gpsg_viz.export import epoch_table, export_format
from gpsg_viz.logs import read_log
from gpsg_viz.pipeline.replay import replay

ARGS = ("--outage", "74", "--method", "kf", "--method", "vd:9", "--gps-lag", "auto")


@pytest.fixture(scope="module")
def expected():
    config = ReplayConfig(
        methods=(parse_method("kf"), parse_method("vd:9")),
        outages=(parse_outage("74"),),
        gps_lag_s=None,
    )
    return replay(read_log(SAMPLE), config)


def _column(table: pa.Table, name: str) -> np.ndarray:
    return np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=np.float64)


def _read(path):
    if path.suffix == ".csv":
        return pacsv.read_csv(path)
    return pq.read_table(path)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_the_table_read_back_is_the_replay(tmp_path, expected, suffix):
    out = tmp_path / f"epochs{suffix}"
    done = run_cli("replay", SAMPLE, *ARGS, "--export", out, "-q")
    assert done.exit_code == 0, done.output
    table = _read(out)
    n = expected.inputs.n
    assert table.num_rows == n
    np.testing.assert_array_equal(_column(table, "epoch"), np.arange(n))
    np.testing.assert_allclose(_column(table, "time_s"), expected.inputs.time_s)
    np.testing.assert_allclose(_column(table, "gps_seen_kmh"), expected.inputs.gps_seen_kmh)
    withheld = np.where(expected.inputs.outage, expected.inputs.gps_kmh, np.nan)
    np.testing.assert_allclose(_column(table, "gps_withheld_kmh"), withheld)
    np.testing.assert_array_equal(_column(table, "outage"), expected.inputs.outage)
    for name, result in expected.methods.items():
        np.testing.assert_allclose(_column(table, f"{name}_kmh"), result.trace.speed_kmh)
        fired = np.zeros(n)
        fired[result.trace.corrections] = 1
        np.testing.assert_array_equal(_column(table, f"{name}_correction"), fired)
        predicted = np.zeros(n)
        predicted[result.trace.predicted] = 1
        np.testing.assert_array_equal(_column(table, f"{name}_prediction"), predicted)
    kf = expected.methods["kf"].trace.extras
    np.testing.assert_allclose(_column(table, "kf_bias_counts"), kf["bias_counts"])
    np.testing.assert_allclose(_column(table, "kf_speed_var_kmh2"), kf["speed_var_kmh2"])
    assert set(_column(table, "gps_lag_s")) == {expected.gps_lag_s}
    assert set(_column(table, "bias_counts")) == {expected.bias.counts}
    assert expected.methods["vd9"].trace.predicted  # the flags are not all zero


def test_parquet_keeps_the_calibrations_in_its_metadata(tmp_path, expected):
    out = tmp_path / "epochs.parquet"
    assert run_cli("replay", SAMPLE, *ARGS, "--export", out, "-q").exit_code == 0
    metadata = json.loads(pq.read_schema(out).metadata[b"gpsg_viz"])
    assert metadata["bias"]["how"] == expected.bias.how
    assert metadata["gps_lag"]["lag_s"] == pytest.approx(expected.gps_lag_s, abs=1e-3)
    assert metadata["forward"]["label"] == "+x"
    assert metadata["start_epoch"] == expected.inputs.start


def test_the_csv_header_is_bare_names_and_the_cells_numbers(tmp_path):
    out = tmp_path / "epochs.csv"
    assert run_cli("replay", SAMPLE, *ARGS, "--export", out, "-q").exit_code == 0
    header, first = out.read_text().splitlines()[:2]
    assert header.startswith("epoch,time_s,gps_seen_kmh,") and '"' not in header
    for cell in first.split(","):
        assert cell == "" or float(cell) == float(cell)


def test_the_reference_speed_is_a_column(tmp_path):
    log, truth = tmp_path / "drive.log", tmp_path / "truth.csv"
    assert run_cli("simulate", log, "--duration", "120", "--truth", truth).exit_code == 0
    out = tmp_path / "epochs.csv"
    done = run_cli("replay", log, "--reference", truth, "--export", out, "-q")
    assert done.exit_code == 0, done.output
    reference = _column(_read(out), "reference_kmh")
    assert np.isfinite(reference).sum() > 100


def test_the_table_has_no_reference_column_without_one(expected):
    assert "reference_kmh" not in epoch_table(expected, read_log(SAMPLE)).column_names


@pytest.mark.parametrize("name", ["out.txt", "out", "-", "out.csv.gz"])
def test_other_names_are_usage_errors(tmp_path, name):
    with pytest.raises(UsageError):
        export_format(name)
    done = run_cli("replay", tmp_path / "missing.log", "--export", tmp_path / name)
    assert done.exit_code == 2, done.output


def test_an_export_beside_another_output_or_in_a_missing_folder_is_refused_first(tmp_path):
    same = tmp_path / "same.csv"
    done = run_cli("replay", SAMPLE, "--metrics-json", same, "--export", same)
    assert done.exit_code == 2 and not same.exists()
    missing = tmp_path / "nowhere" / "epochs.csv"
    metrics = tmp_path / "m.json"
    done = run_cli("replay", SAMPLE, "--metrics-json", metrics, "--export", missing)
    assert done.exit_code == 1 and "does not exist" in done.stderr
    assert not metrics.exists()


PHONE = SAMPLE.parent.parent / "tests" / "data" / "iphone_trip2_excerpt.csv"
SCHEMA_METHODS = ("--method", "kf", "--method", "vd:9", "--method", "hold", "--method", "ad")


def test_the_same_methods_give_the_same_columns_on_every_log(tmp_path):
    simulated = tmp_path / "simulated.log"
    assert run_cli("simulate", simulated, "--duration", "120", "--seed", "5").exit_code == 0
    tables = {}
    for log in (SAMPLE, simulated, PHONE):
        out = tmp_path / f"{log.stem}.csv"
        done = run_cli("replay", log, *SCHEMA_METHODS, "--export", out, "-q")
        assert done.exit_code == 0, done.output
        tables[log] = pacsv.read_csv(out)
    headers = {log: table.column_names for log, table in tables.items()}
    assert headers[SAMPLE] == headers[simulated] == headers[PHONE]
    # every kind of event and series the filter declares, whether this log has it or not
    for column in ("kf_gated", "kf_gate_override", "kf_standstill", "kf_held"):
        assert column in headers[SAMPLE]
    # the barometer's grade: kept on the phone log, empty on the native logs (none there)
    assert np.isfinite(_column(tables[PHONE], "kf_grade_percent")).any()
    assert not np.isfinite(_column(tables[SAMPLE], "kf_grade_percent")).any()
    assert not np.isfinite(_column(tables[simulated], "kf_grade_percent")).any()


def test_every_column_is_one_field_of_one_topic(expected):
    from gpsg_viz.export import export_topics

    columns = epoch_table(expected, read_log(SAMPLE)).column_names
    fields = [column for topic in export_topics(expected) for _, column in topic.fields]
    assert sorted(fields) == sorted(columns) and len(fields) == len(set(fields))
    topics = [topic.name for topic in export_topics(expected)]
    assert len(set(topics)) == len(topics)
    assert {"/gps/speed", "/method/kf/speed", "/method/kf/state", "/calibration"} <= set(topics)
