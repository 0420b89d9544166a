"""Soak the log readers with mutated inputs: read_log on many thousands of faulty files.

    python benchmarks/fuzz_readers.py [--seconds 300] [--examples N] [--seed 1]
                                      [--replay] [--crashes DIR] [--json PATH] [--only I]
    PYTHONPATH=DIR python benchmarks/fuzz_readers.py --atheris [--seconds S] [-libfuzzer-flag]

The seeds are the inputs of tests/test_contract_fuzz.py (recordings/thesis_drive.log,
a 40 s 125 Hz simulated native log, tests/data/iphone_trip2_excerpt.csv,
tests/data/gnsslogger_sample.txt); each input is one of them with one to three
faults (a cut at a random byte, byte flips, inserted random bytes, NUL bytes,
non-UTF-8 bytes, a line of about 1 MB, swapped/duplicated/deleted lines, CRLF or
mixed line ends, a number made extreme with the NMEA checksum made right half
the time, a fix's date made empty, years off or jumping, accelerometer values
beyond 100 g, a cut after whole lines or inside one, a time field made extreme,
the whole file emptied: tests/faults.py). Plain `random` with a seed: the same
seed and count give the same inputs, and input i of a run can be written again
with --only i.

For every input: `read_log` either returns a `Log` (accepted; the Log's
invariants are checked, faults.broken_invariant: fixes strictly increasing from
0, finite and never more than 12 h apart, samples finite, within 100 g and
tagged with an epoch in 0..len(fixes), a barometer sound) or raises a GpsgError
(refused). Any other exception, or a broken invariant, is a bug: it is
counted by where it was raised, and the first input of each kind is written to
--crashes (default benchmarks/out/fuzz_crashes/) for reproduction. With --replay
every accepted log also goes through the replay with the CLI's default options
(readers alone otherwise). --only I writes input I again, reads it and shows the
traceback if there is one.

--atheris runs the same checks under atheris (libFuzzer, coverage-guided) from
the same seeds instead, if it is installed (`pip install atheris`, e.g. with
--target DIR and PYTHONPATH=DIR: it is not a dependency of the project).

Prints the number of inputs tried per source and per fault, accepted/refused,
the most common refusals, and the bugs; exit status 1 when there was a bug.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # the fault vocabulary the suite uses

from faults import (  # noqa: E402
    EXTREMES,
    KINDS,
    NON_UTF8,
    NUMBER,
    SET_BYTES,
    TIME_FAULTS,
    chooser_of_rng,
    with_checksum,
)
from faults import broken_invariant as invariants  # noqa: E402

from gpsg_viz.errors import GpsgError  # noqa: E402
from gpsg_viz.logs import read_log  # noqa: E402

SUFFIX = {"thesis": ".log", "sim125": ".log", "csv": ".csv", "gnsslogger": ".txt"}


def sources(folder: Path) -> dict[str, bytes]:
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_native_log

    params = DriveParams(seed=11, duration_s=40.0, accel_hz=125)
    sim = folder / "sim125.log"
    write_native_log(sim, simulate_drive(params), params)
    return {
        "thesis": (ROOT / "recordings" / "thesis_drive.log").read_bytes(),
        "sim125": sim.read_bytes(),
        "csv": (ROOT / "tests" / "data" / "iphone_trip2_excerpt.csv").read_bytes(),
        "gnsslogger": (ROOT / "tests" / "data" / "gnsslogger_sample.txt").read_bytes(),
    }


def _line_start(data: bytes, at: int) -> int:
    if at == 0:
        return 0
    cut = data.find(b"\n", at - 1)
    return len(data) if cut < 0 else cut + 1


def _insert(rng: random.Random, data: bytes, blob: bytes) -> bytes:
    at = rng.randint(0, len(data))
    if rng.random() < 0.5:
        at = _line_start(data, at)
        blob += b"\n"
    return data[:at] + blob + data[at:]


def apply(rng: random.Random, kind: str, data: bytes) -> bytes:
    """One fault of `kind` applied to `data` (the same kinds as tests/test_contract_fuzz.py)."""
    if kind == "empty":
        return b""
    if kind in TIME_FAULTS:
        return TIME_FAULTS[kind](data, chooser_of_rng(rng))
    if kind == "cut":
        return data[: rng.randint(0, len(data))]
    if kind == "flip":
        out = bytearray(data)
        for _ in range(rng.randint(1, 12)):
            if not out:
                break
            at = rng.randrange(len(out))
            if rng.random() < 0.5:
                out[at] ^= rng.randint(1, 255)
            else:
                out[at] = rng.choice(SET_BYTES)
        return bytes(out)
    if kind == "garbage":
        return _insert(rng, data, rng.randbytes(rng.randint(1, 80)))
    if kind == "nul":
        n = rng.randint(1, 64)
        blob = rng.choice([b"\x00" * n, b"$PGACC,1,2\x00,3*00", b"Fix,gps\x00,1,2"])
        return _insert(rng, data, blob)
    if kind == "non_utf8":
        return _insert(rng, data, rng.choice(NON_UTF8))
    if kind == "huge_line":
        size = rng.choice([1 << 20, (1 << 20) + 1, 1_000_000, 999_983])
        fill = rng.choice([b"A", b",", b"0", b"\xff", b"\x00", b"7,"])
        head = rng.choice([b"", b"$PGACC,", b"$GPRMC,", b"Fix,gps,", b"# "])
        blob = (head + fill * size)[:size]
        at = _line_start(data, rng.randint(0, len(data)))
        return data[:at] + blob + rng.choice([b"\n", b"\r\n", b""]) + data[at:]
    if kind == "crlf":
        how = rng.choice(["all", "some", "cr"])
        if how == "all":
            return data.replace(b"\n", b"\r\n")
        if how == "cr":
            return data.replace(b"\n", b"\r")
        lines = data.split(b"\n")
        picked = {rng.randrange(len(lines)) for _ in range(rng.randint(0, 20))}
        return b"\n".join(line + b"\r" if i in picked else line for i, line in enumerate(lines))
    lines = data.splitlines(keepends=True)
    if kind == "number":
        if not lines:
            return data
        i = rng.randrange(len(lines))
        numbers = list(NUMBER.finditer(lines[i]))
        if not numbers:
            return data
        m = rng.choice(numbers)
        line = lines[i][: m.start()] + rng.choice(EXTREMES) + lines[i][m.end() :]
        lines[i] = with_checksum(line) if rng.random() < 0.5 else line
        return b"".join(lines)
    if len(lines) < 2:
        return data
    i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
    if kind == "swap":
        lines[i], lines[j] = lines[j], lines[i]
    elif kind == "duplicate":
        lines.insert(j, lines[i] * rng.randint(1, 3))
    elif kind == "delete":
        del lines[i : i + rng.randint(1, 40)]
    return b"".join(lines)


def mutate(rng: random.Random, data: bytes) -> tuple[tuple[str, ...], bytes]:
    weights = [0.25 if kind == "empty" else 1.0 for kind in KINDS]  # empty stops the rest
    kinds = rng.choices(KINDS, weights, k=rng.randint(1, 3))
    for kind in kinds:
        data = apply(rng, kind, data)
    return tuple(kinds), data


def case(seed: int, index: int, seeds: dict[str, bytes]) -> tuple[str, tuple[str, ...], bytes]:
    """Input `index` of a run with `seed`: (source, faults, bytes); independent of the others."""
    rng = random.Random(f"{seed}:{index}")
    source = rng.choice(sorted(seeds))
    kinds, data = mutate(rng, seeds[source])
    return source, kinds, data


def _where(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    ours = [f for f in frames if "gpsg_viz" in f.filename] or frames
    last = ours[-1]
    return f"{type(exc).__name__} at {Path(last.filename).name}:{last.lineno} ({last.name})"


def _refusal(exc: GpsgError) -> str:
    """A refusal's message without the path and numbers, for counting."""
    text = exc.message
    for ch in "0123456789":
        text = text.replace(ch, "#")
    return f"{type(exc).__name__}: {text[:90]}"


class Soak:
    """Counts of one soak: inputs per source and fault, outcomes, refusals, bugs."""

    def __init__(self, folder: Path, crashes: Path, replay: bool):
        self.folder, self.crashes = folder, crashes
        self.tried: Counter[str] = Counter()
        self.faults: Counter[str] = Counter()
        self.outcome: Counter[str] = Counter()
        self.refusals: Counter[str] = Counter()
        self.bugs: Counter[str] = Counter()
        self.first_input: dict[str, str] = {}
        self.started = time.monotonic()
        self.config = None
        if replay:
            from gpsg_viz.cli.options import MethodOptions, OutageOptions, build_config
            from gpsg_viz.config import DEFAULT_METHODS

            self.config = build_config(
                MethodOptions(), OutageOptions(), default_methods=DEFAULT_METHODS
            )

    def run(self, source: str, kinds: tuple[str, ...], data: bytes, label: str) -> str | None:
        """Read one input; return the bug it showed, if any."""
        self.tried[source] += 1
        for kind in set(kinds):
            self.faults[kind] += 1
        path = self.folder / f"input{SUFFIX.get(source, '.log')}"
        path.write_bytes(data)
        bug = None
        try:
            log = read_log(path)
            bug = invariants(log)
            if bug is not None:
                bug = f"invariant: {bug}"
            elif self.config is not None:
                from gpsg_viz.pipeline.replay import replay

                try:
                    replay(log, self.config)
                except GpsgError as exc:
                    self.outcome["accepted, replay refused"] += 1
                    self.refusals["replay " + _refusal(exc)] += 1
                else:
                    self.outcome["accepted, replayed"] += 1
            else:
                self.outcome["accepted"] += 1
        except GpsgError as exc:
            self.outcome["refused"] += 1
            self.refusals[_refusal(exc)] += 1
        except Exception as exc:  # a bug: not a GpsgError
            bug = _where(exc)
        if bug is not None:
            self.outcome["bug"] += 1
            self.bugs[bug] += 1
            if bug not in self.first_input:
                self.crashes.mkdir(parents=True, exist_ok=True)
                digest = hashlib.sha256(data).hexdigest()[:12]
                target = self.crashes / f"{source}_{label}_{digest}{SUFFIX.get(source, '.log')}"
                target.write_bytes(data)
                self.first_input[bug] = f"{target} ({label}, faults {'+'.join(kinds) or '-'})"
        return bug

    def report(self, how: str, json_path: Path | None) -> int:
        elapsed = time.monotonic() - self.started
        total = sum(self.tried.values())
        print(f"{total} inputs in {elapsed:.0f} s ({how}); by source: {dict(self.tried)}")
        if self.faults:
            applied = ", ".join(f"{k} {self.faults[k]}" for k in KINDS)
            print(f"faults applied (an input may carry up to 3): {applied}")
        print("outcomes: " + ", ".join(f"{k} {v}" for k, v in self.outcome.most_common()))
        print("most common refusals:")
        for reason, n in self.refusals.most_common(12):
            print(f"  {n:6d}  {reason}")
        if self.bugs:
            print("BUGS (exceptions other than GpsgError, or broken invariants):")
            for bug, n in self.bugs.most_common():
                print(f"  {n:6d}  {bug}\n          first: {self.first_input[bug]}")
        else:
            print("no bugs: every input was accepted with a sound Log or refused with a GpsgError")
        if json_path is not None:
            document = {
                "how": how,
                "inputs": total,
                "seconds": round(elapsed, 1),
                "by_source": dict(self.tried),
                "faults": dict(self.faults),
                "outcomes": dict(self.outcome),
                "refusals": dict(self.refusals.most_common()),
                "bugs": {
                    bug: {"count": n, "first": self.first_input[bug]}
                    for bug, n in self.bugs.items()
                },
            }
            json_path.write_text(json.dumps(document, indent=2) + "\n")
        sys.stdout.flush()
        return 1 if self.bugs else 0


def run_atheris(soak: Soak, seeds: dict[str, bytes], seconds: float, json_path, rest) -> None:
    """Coverage-guided: libFuzzer (atheris) mutates the seeds; stops after `seconds`."""
    import atheris  # pip install atheris (not a dependency of the project)

    corpus = soak.folder / "corpus"
    corpus.mkdir()
    for name, data in seeds.items():
        (corpus / name).write_bytes(data)
    inputs = 0

    def one(data: bytes) -> None:
        nonlocal inputs
        inputs += 1
        soak.run("atheris", (), data, f"atheris{inputs}")
        if time.monotonic() - soak.started > seconds:
            code = soak.report("atheris, coverage-guided", json_path)
            os._exit(code)  # atheris.Fuzz() never returns

    atheris.instrument_all()
    atheris.Setup([sys.argv[0], "-rss_limit_mb=4096", *rest, str(corpus)], one)
    atheris.Fuzz()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=300.0, help="stop after this long")
    parser.add_argument("--examples", type=int, default=None, help="stop after this many")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--replay", action="store_true", help="also replay accepted logs")
    parser.add_argument("--only", type=int, default=None, help="write input I and read it")
    parser.add_argument(
        "--crashes", type=Path, default=ROOT / "benchmarks" / "out" / "fuzz_crashes"
    )
    parser.add_argument("--json", type=Path, default=None, help="write the counts as JSON here")
    parser.add_argument(
        "--atheris", action="store_true", help="coverage-guided with atheris; extra args to it"
    )
    args, rest = parser.parse_known_args()
    if rest and not args.atheris:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")

    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        seeds = sources(folder)
        soak = Soak(folder, args.crashes, args.replay)
        if args.atheris:
            run_atheris(soak, seeds, args.seconds, args.json, rest)
        if args.only is not None:
            source, kinds, data = case(args.seed, args.only, seeds)
            print(f"input {args.only}: {source}, faults {'+'.join(kinds)}, {len(data)} bytes")
            path = folder / f"input{SUFFIX[source]}"
            path.write_bytes(data)
            try:
                read_log(path)
            except GpsgError as exc:
                print(f"refused: {exc}")
            else:
                print("accepted")
            return 0
        index = 0
        while time.monotonic() - soak.started < args.seconds:
            if args.examples is not None and index >= args.examples:
                break
            source, kinds, data = case(args.seed, index, seeds)
            soak.run(source, kinds, data, f"input{index}")
            index += 1
        return soak.report(f"seed {args.seed}", args.json)


if __name__ == "__main__":
    sys.exit(main())
