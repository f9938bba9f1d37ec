"""Console progress: the epoch total follows the time budget, a long phase prints lines off a
terminal, and TorchRL's log lines carry no colour codes into files."""

import logging

from ltl_torchrl.train import progress


def test_the_epoch_total_follows_the_time_budget():
    assert progress.epochs_left(0, 30, 0.0, 660.0) == 30  # nothing measured yet
    assert progress.epochs_left(2, 30, 200.0, 660.0) == 7  # 100 s an epoch: 5 more
    assert progress.epochs_left(2, 4, 200.0, 6600.0) == 4  # the epoch count ends it first
    assert progress.epochs_left(7, 30, 700.0, 660.0) == 8  # past the budget: one more at most


def test_off_a_terminal_a_long_phase_prints_plain_lines(capsys, monkeypatch):
    monkeypatch.setattr(progress, "on_terminal", lambda: False)
    assert list(progress.bar(range(3), "epoch 1: fit", 3, "pass", every=0.0)) == [0, 1, 2]
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(" in ")[0] for line in lines] == [
        "epoch 1: fit: 1/3 pass", "epoch 1: fit: 2/3 pass", "epoch 1: fit: 3/3 pass"]


def test_torchrl_log_lines_lose_their_colour_codes_off_a_terminal(monkeypatch):
    import torchrl  # noqa: F401  (installs its coloured handler)

    monkeypatch.setattr(progress, "on_terminal", lambda: False)
    progress.plain_library_logs()
    record = logging.LogRecord("torchrl", logging.INFO, __file__, 1, "hello", None, None)
    for handler in logging.getLogger("torchrl").handlers:
        assert "\x1b[" not in handler.format(record) and "hello" in handler.format(record)
