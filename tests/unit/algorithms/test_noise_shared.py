"""One noise table per machine: the first process writes it, the others map the same file;
a file that is not exactly the seed's table, or that others may write, is not used."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from es_optimizer.algorithms import noise

SIZE = 200_000


@pytest.fixture
def shared_dir(tmp_path, monkeypatch):
    monkeypatch.setenv(noise.NOISE_DIR_ENV, str(tmp_path))
    return tmp_path


def test_processes_map_one_file_with_the_seeds_numbers(shared_dir):
    first = noise.NoiseTable(5, SIZE)
    assert first.shared and isinstance(first.data.base, np.memmap)  # the file, mapped
    files = list(shared_dir.glob("es_ros2_noise_5_200000_*.f32"))
    assert len(files) == 1 and files[0].stat().st_mode & 0o222 == 0, "read-only for all"
    code = ("import numpy as np; from es_optimizer.algorithms.noise import NoiseTable;"
            f"t = NoiseTable(5, {SIZE}); print(t.shared, float(np.asarray(t.data).sum()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ}, check=True).stdout.split()
    assert out[0] == "True" and float(out[1]) == float(np.asarray(first.data).sum())
    private = noise._draw(5, SIZE)
    np.testing.assert_array_equal(np.asarray(first.data), private)


def test_a_tampered_or_writable_file_is_not_used(shared_dir):
    path = noise._shared_path(6, SIZE)
    fake = noise._draw(6, SIZE)
    fake[3] += 1.0
    fake.tofile(path)
    os.chmod(path, 0o444)
    table = noise.NoiseTable(6, SIZE)
    assert not table.shared
    np.testing.assert_array_equal(table.data, noise._draw(6, SIZE))
    os.chmod(path, 0o666)
    noise._draw(6, SIZE).tofile(path)
    assert not noise.NoiseTable(6, SIZE).shared, "others may write it"


def test_at_most_a_few_tables_stay_and_the_switch_turns_it_off(shared_dir, monkeypatch):
    for seed in range(10):
        noise.NoiseTable(seed, SIZE)
    assert len(list(shared_dir.glob("es_ros2_noise_*.f32"))) == noise.KEEP_SHARED
    monkeypatch.setenv(noise.NOISE_DIR_ENV, "")
    assert not noise.NoiseTable(11, SIZE).shared
