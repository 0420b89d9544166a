"""Samples kept on disk (gpsg_viz/logs/spill.py): what goes in comes back, in time."""

from __future__ import annotations

import pickle
import tempfile
from pathlib import Path

import numpy as np
import pytest

from gpsg_viz.logs.model import AccelSamples
from gpsg_viz.logs.spill import SampleSpill

FIX_TIME_S = np.array([0.0, 1.0, 2.0, 3.0])
# epochs 0 (before the first fix) .. 4 (after the last): 2, 4, 1, 3, 2 samples
EPOCH = np.array([0, 0, 1, 1, 1, 1, 2, 3, 3, 3, 4, 4])
TICK = np.array([400, 1000, 1240, 1500, 1740, 2000, 3000, 3300, 3600, 4010, 4500, 4800])
COUNTS = np.column_stack([np.arange(12.0), -np.arange(12.0), np.full(12, 64.0)])


def spilled(pieces: list[int], tick: np.ndarray | None = TICK):
    spill = SampleSpill()
    lo = 0
    for size in pieces:
        hi = lo + size
        ticks = np.zeros(size, dtype=np.int64) if tick is None else tick[lo:hi]
        spill.append(COUNTS[lo:hi], ticks, EPOCH[lo:hi], 0 if tick is not None else size)
        lo = hi
    assert lo == EPOCH.size
    return spill.samples(FIX_TIME_S)


@pytest.mark.parametrize("pieces", [[12], [1] * 12, [3, 4, 5], [2, 1, 6, 3], [7, 5]])
def test_samples_come_back_whatever_the_pieces(pieces):
    samples = spilled(pieces)
    assert len(samples) == 12
    np.testing.assert_array_equal(samples.counts, COUNTS)
    np.testing.assert_array_equal(samples.epoch, EPOCH)
    np.testing.assert_array_equal(samples.tick_ms, TICK)
    np.testing.assert_array_equal(samples.time_s, spilled([12]).time_s)


def test_counts_that_are_no_int32_come_back_bit_for_bit():
    # int32 counts are kept as such; a chunk with any other value keeps float64
    odd = COUNTS + 0.0  # (-0.0 + 0.0 is 0.0: row 0's -0.0 would make its chunk float64)
    odd[7] = [0.5, -0.0, 2.0**31]  # a fraction, a negative zero, one beyond int32
    odd[9] = [np.nan, np.inf, -(2.0**31)]
    spill = SampleSpill()
    for lo, hi in ((0, 5), (5, 8), (8, 12)):  # int32, float64, float64
        spill.append(odd[lo:hi], TICK[lo:hi], EPOCH[lo:hi], 0)
    samples = spill.samples(FIX_TIME_S)
    assert [chunk.compact for chunk in spill._chunks] == [True, False, False]
    assert samples.counts.dtype == np.float64
    np.testing.assert_array_equal(samples.counts.view(np.int64), odd.view(np.int64))
    np.testing.assert_array_equal(samples.epoch, EPOCH)


def test_ticks_put_each_epochs_last_sample_on_its_fix():
    # last ticks of epochs 1, 2, 3: 2000, 3000, 4010 -> fix - tick/1000 = -1, -1, -1.01;
    # epoch 0 (fix 0 at 0 s, last tick 1000) -> -1: the median offset is -1 s
    samples = spilled([5, 7])
    assert samples.clock.uses_ticks
    np.testing.assert_allclose(samples.time_s, TICK / 1000.0 - 1.0)


def test_without_ticks_samples_spread_evenly_over_their_epoch():
    # epoch k covers (t_(k-1), t_k]; the first epoch and the one after the last fix
    # borrow the median fix interval (1 s): (-1, 0] and (3, 4]
    samples = spilled([4, 8], tick=None)
    assert not samples.clock.uses_ticks and samples.tick_ms is None
    expected = [-0.5, 0.0, 0.25, 0.5, 0.75, 1.0, 2.0, 2 + 1 / 3, 2 + 2 / 3, 3.0, 3.5, 4.0]
    np.testing.assert_allclose(samples.time_s, expected)


def test_ticks_that_run_backwards_fall_back_to_spreading():
    backwards = TICK.copy()
    backwards[7] = 100
    samples = spilled([6, 6], tick=backwards)
    assert not samples.clock.uses_ticks
    np.testing.assert_allclose(samples.time_s, spilled([12], tick=None).time_s)


def test_blocks_cover_the_samples_in_order():
    samples = spilled([5, 7])
    blocks = list(samples.blocks(rows=3))
    assert [b.start for b in blocks] == [0, 3, 5, 8, 11]
    np.testing.assert_array_equal(np.concatenate([b.counts for b in blocks]), COUNTS)
    np.testing.assert_array_equal(np.concatenate([b.time_s for b in blocks]), samples.time_s)


def test_pickled_samples_travel_as_arrays():
    samples = spilled([5, 7])
    again = pickle.loads(pickle.dumps(samples))
    assert isinstance(again, AccelSamples)
    np.testing.assert_array_equal(again.counts, COUNTS)
    np.testing.assert_array_equal(again.time_s, samples.time_s)


def test_the_file_has_no_name_left_behind():
    # unlinked from the start: nothing to clean up, whatever way the process ends
    folder = Path(tempfile.gettempdir())
    samples = spilled([12])
    assert not list(folder.glob("gpsg-viz-samples-*"))
    assert len(samples) == 12


def test_a_full_temporary_folder_is_one_clear_error(tmp_path, monkeypatch):
    from conftest import SAMPLE, run_cli

    import gpsg_viz.logs.spill as spill_module

    class FullFile:
        def write(self, _data):
            raise OSError(28, "No space left on device")

        def close(self):
            pass

    monkeypatch.setattr(spill_module.tempfile, "TemporaryFile", lambda **_: FullFile())
    out = tmp_path / "out.rrd"
    result = run_cli("replay", SAMPLE, "--save", out)
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0] and "TMPDIR" in lines[0]
    assert not out.exists()


def test_array_attributes_read_only_their_columns_once_while_in_use(monkeypatch):
    import gc

    from gpsg_viz.logs import spill as spill_module

    samples = spilled([3, 4, 5])
    sizes: list[int] = []
    pread = spill_module.os.pread

    def counted(fd: int, size: int, offset: int) -> bytes:
        sizes.append(size)
        return pread(fd, size, offset)

    monkeypatch.setattr(spill_module.os, "pread", counted)
    counts = samples.counts
    counts_bytes = 3 * 3 * 8 + 9 * 3 * 4  # float64 in the first piece (its -0.0), else int32
    assert sum(sizes) == counts_bytes  # the counts alone, not the ticks
    assert samples.counts is counts and sum(sizes) == counts_bytes  # asked again: not read
    sizes.clear()
    time_s = samples.time_s
    assert sum(sizes) == 12 * 8 and samples.time_s is time_s  # the ticks alone, once
    sizes.clear()
    epoch = samples.epoch
    assert not sizes  # the epochs are in memory already (runs)
    np.testing.assert_array_equal(epoch, EPOCH)
    np.testing.assert_array_equal(counts, COUNTS)
    np.testing.assert_array_equal(samples.in_memory().time_s, time_s)
    del counts  # nobody holds it: not kept, read again when asked
    gc.collect()
    again = samples.counts
    assert sizes and np.array_equal(again, COUNTS)
