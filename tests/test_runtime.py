"""Run directories and checkpoint files: one writer per run directory, leftovers of a killed
writer removed, files written with the usual permissions."""

import os
import stat
import subprocess
import sys
import time

import pytest

from ltl_torchrl.runtime import ConfigError, run_dir, save_checkpoint


def test_a_second_process_cannot_write_into_a_run_directory(tmp_path):
    hold = subprocess.Popen([sys.executable, "-c",
                             "import sys, time; from ltl_torchrl.runtime import run_dir; "
                             f"run_dir({str(tmp_path)!r}, 'run'); print('held', flush=True); "
                             "time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    try:
        assert hold.stdout.readline().strip() == "held"
        with pytest.raises(ConfigError, match=rf"in use by another process \(pid {hold.pid}\)"):
            run_dir(tmp_path, "run")
        assert run_dir(tmp_path, "other") == tmp_path / "other"  # other runs are free
    finally:
        hold.kill()
        hold.wait()
    for _ in range(50):  # the kernel drops a dead process's lock
        try:
            assert run_dir(tmp_path, "run") == tmp_path / "run"
            break
        except ConfigError:
            time.sleep(0.1)
    assert run_dir(tmp_path, "run") == tmp_path / "run"  # the same process may come back


def test_leftover_temporary_files_are_removed_and_files_are_not_private(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    orphan = d / ".checkpoint.pt.abc123.tmp"
    orphan.write_bytes(b"x" * 1024)
    assert run_dir(tmp_path, "run") == d and not orphan.exists()
    path = save_checkpoint(d / "checkpoint.pt", {"kind": "test"})
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
