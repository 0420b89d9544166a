"""Real device logs end to end: an iPhone in a car (MIT, ../shared/data) and our excerpt of it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import rrd
from conftest import SHARED, run_cli

IPHONE = SHARED / "data" / "ikhyd_iphone_car"
EXCERPT = Path(__file__).parent / "data" / "iphone_trip2_excerpt.csv"


def replay_metrics(log: Path, tmp_path: Path, *args: str) -> tuple[dict, Path]:
    metrics, out = tmp_path / "m.json", tmp_path / "out.rrd"
    result = run_cli("replay", log, "--save", out, "--metrics-json", metrics, *args)
    assert result.exit_code == 0, result.output
    return json.loads(metrics.read_text()), out


@pytest.mark.parametrize("name", ["trip2_with_obd.csv", "sample_trip.csv"])
def test_iphone_drive_replays_with_the_forward_axis_found(name, tmp_path):
    if not IPHONE.is_dir():
        pytest.skip("../shared/data is not here")
    doc, out = replay_metrics(IPHONE / name, tmp_path, "--forward", "auto", "--start", "0")
    assert doc["input"]["format"] == "csv"
    forward = doc["forward"]
    # the phone lies flat, top towards the front: iOS reads -y when the car speeds up
    assert forward["mode"] == "auto" and forward["reliable"] and forward["label"] == "-y"
    assert forward["correlation"] > 0.8
    assert doc["gps_lag"]["reliable"] and 0 <= doc["gps_lag_s"] < 1.0
    assert len(doc["methods"]["vd9"]["corrections"]) > 0
    found = rrd.entities(out)
    assert {"/speed/gps", "/speed/vd9", "/accel/raw", "/calibration/forward"} <= found
    epochs, _ = rrd.scalars(out, "/speed/gps")
    assert len(epochs) > 100


def test_csv_excerpt_replays_with_an_outage(tmp_path):
    doc, out = replay_metrics(EXCERPT, tmp_path, "--start", "0", "--outage", "8", "--gps-lag", "0")
    assert doc["input"]["format"] == "csv" and doc["epochs"] >= 14
    for method in doc["methods"].values():
        assert method["outage"] is not None  # the withheld phone GPS is the reference
    _, raw = rrd.scalars(out, "/accel/raw", timeline="time")
    assert raw.shape == (400, 3)  # every row of the excerpt carries one sample


def test_csv_columns_and_units_from_the_command_line(tmp_path):
    # the excerpt with its speed column renamed and given in km/h: found only by the options
    lines = EXCERPT.read_text().splitlines()
    header = lines[0].split(",")
    speed = header.index("Speed(m/s)")
    header[speed] = "v"
    rows = [header] + [line.split(",") for line in lines[1:]]
    for row in rows[1:]:
        row[speed] = f"{float(row[speed]) * 3.6:.4f}"
    renamed = tmp_path / "renamed.csv"
    renamed.write_text("\n".join(",".join(row) for row in rows) + "\n")
    refused = run_cli("info", renamed, "--json")
    assert refused.exit_code == 1 and "speed" in refused.output
    mapped = run_cli("info", renamed, "--json", "--columns", "speed=v", "--speed-unit", "km/h")
    assert mapped.exit_code == 0, mapped.output
    original = json.loads(run_cli("info", EXCERPT, "--json").stdout)
    assert json.loads(mapped.stdout)["speed_kmh"] == original["speed_kmh"]
    bad = run_cli("info", renamed, "--columns", "speed")
    assert bad.exit_code == 2 and "ROLE=HEADER" in bad.output


def test_gnsslogger_provider_from_the_command_line():
    sample = Path(__file__).parent / "data" / "gnsslogger_sample.txt"
    gps = json.loads(run_cli("info", sample, "--json").stdout)
    fused = json.loads(run_cli("info", sample, "--json", "--provider", "FLP").stdout)
    assert gps["format"] == fused["format"] == "gnsslogger"
    assert gps["fixes"] != fused["fixes"] or gps["metadata"] != fused["metadata"]
