"""The device matrix: every method's defaults scored on each simulated device class.

    python benchmarks/device_matrix.py                       # every class, seeds 1-3
    python benchmarks/device_matrix.py --seeds 5 --classes thesis,highway
    python benchmarks/device_matrix.py --json matrix.json --markdown docs/device_matrix.md

For each class of gpsg_viz.simulate.devices and each seed, the class's log is written
to a temporary folder and scored by the real CLI, as a user would run it:
`python -m gpsg_viz compare LOG --method vd:1 ... --method hold --outage-every 10
--outage-length 30 --json`, defaults otherwise (lag, bias, forward axis, grade and
standstill all estimated). The documents name the methods vd1, vd5, vd9, ad, kf and
hold, and add `sensor`, the uncorrected integration. From each JSON document the sweep's
summary per method is read (gpsg_viz.fleet.merge.summaries, as the fleet reads compare
documents; the fields real_scores.py takes from the same summaries): the error at each
outage's end against the withheld GPS speed. Over a class's seeds the outages are
pooled: the mean is over all of them, the worst the worst of any. Each method is also
given as a ratio to holding the last GPS speed (`hold`), and kf is flagged where its
mean is over FLAG_MEAN x hold's or its worst over FLAG_WORST x hold's.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gpsg_viz.fleet.merge import summaries  # noqa: E402
from gpsg_viz.simulate.devices import (  # noqa: E402
    DEVICE_CLASSES,
    PHONE_FIELDS,
    describe,
    device_class,
)

METHODS = ("vd:1", "vd:5", "vd:9", "ad", "kf", "hold")
EVERY_S, LENGTH_S = 10.0, 30.0
FLAG_MEAN, FLAG_WORST = 1.1, 1.2
BASELINE, WATCHED = "hold", "kf"


class MatrixError(Exception):
    """A class's log the CLI could not score: one line, naming the class and seed."""


def compare_command(log: Path) -> list[str]:
    methods = [arg for m in METHODS for arg in ("--method", m)]
    return [
        sys.executable,
        "-m",
        "gpsg_viz",
        "compare",
        str(log),
        *methods,
        "--outage-every",
        f"{EVERY_S:g}",
        "--outage-length",
        f"{LENGTH_S:g}",
        "--json",
    ]


def end_errors(document: dict) -> dict[str, tuple[float, float, int]]:
    """Per method: (mean, worst) error at the outages' end in km/h, and how many outages."""
    out = {}
    for name, summary in summaries(document).items():
        if summary is None or summary["mean_end_abs_kmh"] is None:
            continue
        out[name] = (summary["mean_end_abs_kmh"], summary["worst_end_abs_kmh"], summary["outages"])
    return out


def _per_seed_json(errors: dict[str, tuple[float, float, int]]) -> dict[str, dict]:
    return {
        m: {"mean_end_kmh": mean, "worst_end_kmh": worst, "outages": n}
        for m, (mean, worst, n) in errors.items()
    }


def calibration(document: dict) -> dict[str, object]:
    """What the replay estimated on the log: lag, bias, forward axis, standstill, grade."""
    return {
        "gps_lag_s": document["gps_lag_s"],
        "bias_counts": document["bias_counts"],
        "forward": document["forward"]["label"],
        "standstill": document["standstill"]["detector"],
        "standstill_fraction": document["standstill"].get("fraction"),
        "grade": document["grade"]["source"],
    }


def score_class(name: str, seed: int, folder: Path) -> dict:
    """The class's log for `seed`, scored by the CLI: per method and what was estimated."""
    device = device_class(name, seed)
    log = folder / f"{name}_{seed}{device.suffix}"
    device.write(log)
    done = subprocess.run(compare_command(log), cwd=ROOT, capture_output=True, text=True)
    log.unlink()
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise MatrixError(f"{name} seed {seed}: compare exited {done.returncode}: {last}")
    document = json.loads(done.stdout)[0]
    return {
        "methods": end_errors(document),
        "calibration": calibration(document),
        "tool": document["tool"],
    }


def pooled(per_seed: list[dict[str, tuple[float, float, int]]]) -> dict[str, dict]:
    """Per method over the seeds: the mean over every outage, the worst of any, the count."""
    out: dict[str, dict] = {}
    for method in dict.fromkeys(m for seed in per_seed for m in seed):  # the documents' order
        runs = [seed[method] for seed in per_seed if method in seed and seed[method][2] > 0]
        n = sum(r[2] for r in runs)
        if not n:
            continue
        out[method] = {
            "outages": n,
            "mean_end_kmh": sum(r[0] * r[2] for r in runs) / n,
            "worst_end_kmh": max(r[1] for r in runs),
        }
    base = out.get(BASELINE)
    for figures in out.values():
        for key, ratio in (("mean_end_kmh", "mean_vs_hold"), ("worst_end_kmh", "worst_vs_hold")):
            ok = base is not None and base[key] > 0
            figures[ratio] = figures[key] / base[key] if ok else None
    kf = out.get(WATCHED)
    if kf is not None:
        kf["flags"] = [
            text
            for ratio, limit, text in (
                (kf["mean_vs_hold"], FLAG_MEAN, f"mean > {FLAG_MEAN:g}x hold"),
                (kf["worst_vs_hold"], FLAG_WORST, f"worst > {FLAG_WORST:g}x hold"),
            )
            if ratio is not None and ratio > limit
        ]
    return out


def _ratio(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def matrix_table(result: dict[str, dict]) -> str:
    lines = [
        "| class | method | outages | mean end (km/h) | worst end (km/h) | mean / hold "
        "| worst / hold | flag |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, entry in result.items():
        for method, f in entry["pooled"].items():
            flag = "; ".join(f"**{t}**" for t in f.get("flags", []))
            lines.append(
                f"| {name} | {method} | {f['outages']} | {f['mean_end_kmh']:.2f} | "
                f"{f['worst_end_kmh']:.2f} | {_ratio(f['mean_vs_hold'])} | "
                f"{_ratio(f['worst_vs_hold'])} | {flag} |"
            )
    return "\n".join(lines)


def calibration_table(result: dict[str, dict]) -> str:
    lines = [
        "| class | seed | true GPS lag (s) | lag found (s) | bias (counts) | forward "
        "| standstill detector (fraction standing) | grade from |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, entry in result.items():
        for seed, run in entry["seeds"].items():
            c = run["calibration"]
            fraction = c["standstill_fraction"]
            still = c["standstill"] + ("" if fraction is None else f" ({fraction:.2f})")
            lines.append(
                f"| {name} | {seed} | {entry['true_gps_lag_s']:g} | {c['gps_lag_s']:.2f} | "
                f"{c['bias_counts']:.2f} | {c['forward']} | {still} | {c['grade'] or 'none'} |"
            )
    return "\n".join(lines)


def _prose(text: str) -> str:
    return textwrap.fill(text, width=88, break_on_hyphens=False, break_long_words=False)


def markdown(result: dict[str, dict], seeds: int, tool: str) -> str:
    """The docs page: what each class emulates, how to rerun, the matrix, the calibration."""
    classes = ",".join(result)
    rerun = "python benchmarks/device_matrix.py --markdown docs/device_matrix.md"
    if seeds != 3:
        rerun += f" --seeds {seeds}"
    if list(result) != list(DEVICE_CLASSES):
        rerun += f" --classes {classes}"
    parts = [
        "# Device matrix",
        "",
        _prose(
            "Every method's defaults judged on device classes beyond the thesis drive and "
            "the two iPhone trips: each class is a seeded recipe of the simulator "
            "(`gpsg_viz/simulate/devices.py`), written as the log its device would write "
            "(`gpsg-viz simulate OUT --device NAME`), then scored by `gpsg-viz compare` "
            f"with {LENGTH_S:g} s outages every {EVERY_S:g} s and every calibration "
            "estimated. The error is the method's speed against the withheld GPS speed at "
            f"each outage's end, pooled over seeds 1-{seeds}."
        ),
        "",
        "## The classes",
        "",
    ]
    for name in result:
        cls = DEVICE_CLASSES[name]
        parts.append(f"- **{name}** ({cls.writes}): {cls.summary}.")
        parts.extend(
            f"  - `{line}`" for line in describe(r for r in cls.fields if r not in PHONE_FIELDS)
        )
    parts += [
        "",
        _prose(
            "The thesis class writes the native log. The phone classes write an "
            "iPhone-style CSV (SensorLog's column names, axes in g as iOS reports them, GPS "
            "speed in m/s, no barometer column), but the barometer class, which writes an "
            "iPhone's Sensor Logger export (a .zip, its Barometer.csv included); all of "
            "them start from these rows, which their own follow:"
        ),
        "",
        *(f"- `{line}`" for line in describe(PHONE_FIELDS)),
        "",
        "## Rerun",
        "",
        f"    {rerun}",
        "",
        _prose(
            "(`--json PATH` writes the figures; each class's log is written to a temporary "
            f"folder and removed.) This page was written by that command, with {tool}."
        ),
        "",
        "## End-of-outage error",
        "",
        _prose(
            "Ratios are to `hold` (the last GPS speed held through the outage); kf is "
            f"flagged where its mean is over {FLAG_MEAN:g}x hold's or its worst over "
            f"{FLAG_WORST:g}x."
        ),
        "",
        matrix_table(result),
        "",
        "## What the replay estimated",
        "",
        calibration_table(result),
        "",
    ]
    return "\n".join(parts)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="seeds 1..N per class (default 3)")
    parser.add_argument(
        "--classes", default=",".join(DEVICE_CLASSES), help="comma-separated class names"
    )
    parser.add_argument("--json", type=Path, help="also write the figures here")
    parser.add_argument("--markdown", type=Path, help="also write the docs page here")
    args = parser.parse_args()
    names = [n.strip() for n in args.classes.split(",") if n.strip()]
    unknown = [n for n in names if n not in DEVICE_CLASSES]
    if unknown or not names or args.seeds < 1:
        why = f"unknown class {unknown[0]!r}" if unknown else "no class, or --seeds under 1"
        parser.error(f"{why}; classes: {', '.join(DEVICE_CLASSES)}")
    result: dict[str, dict] = {}
    tool = "gpsg-viz"
    try:
        with tempfile.TemporaryDirectory() as folder:
            for name in names:
                seeds = range(1, args.seeds + 1)
                runs = {seed: score_class(name, seed, Path(folder)) for seed in seeds}
                tool = "{name} {version}".format(**runs[1].pop("tool"))
                for run in list(runs.values())[1:]:
                    run.pop("tool")
                result[name] = {
                    "true_gps_lag_s": device_class(name).params().gps_lag_s,
                    "pooled": pooled([run["methods"] for run in runs.values()]),
                    "seeds": runs,
                }
                print(f"{name}: {args.seeds} seeds scored", file=sys.stderr, flush=True)
    except MatrixError as exc:
        print(f"device_matrix: {exc}", file=sys.stderr)
        return 1
    print(matrix_table(result))
    if args.json:
        for entry in result.values():
            for run in entry["seeds"].values():
                run["methods"] = _per_seed_json(run["methods"])
        document = {"tool": tool, "every_s": EVERY_S, "length_s": LENGTH_S, "classes": result}
        args.json.write_text(json.dumps(document, indent=2) + "\n")
    if args.markdown:
        args.markdown.write_text(markdown(result, args.seeds, tool))
    return 0


if __name__ == "__main__":
    sys.exit(main())
