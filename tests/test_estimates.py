"""Issue 21 item 7: ``run SCENARIO --help`` says how many trials and about how long; the progress
line says the trials done of the total and the time left; tables fit 100 columns; a notice shows
once per run."""

from __future__ import annotations

import logging

from fesmj.cli import scenario_help
from fesmj.experiment.estimate import duration_text, estimate, remaining_text
from fesmj.experiment.notices import quiet_repeats
from fesmj.experiment.options import RunOptions
from fesmj.experiment.registry import table
from fesmj.experiment.report import print_table


def test_help_says_trials_and_about_how_long():
    text = scenario_help("leg-fatigue-30s")
    assert text is not None and "trials:       60 at the defaults" in text
    line = next(x for x in text.splitlines() if x.strip().startswith("time:"))
    assert "1800 s simulated" in line and "approximate" in line and (" s " in line or "min" in line)
    tasks = scenario_help("leg-identification")
    assert tasks is not None and "trials whose length is found as they run" in tasks


def test_the_estimate_grows_with_the_simulated_time_and_shrinks_with_workers():
    sc = table("scenario")["leg-tracking"]
    short = estimate(sc.jobs(RunOptions(duration=10.0)), workers=1)
    long = estimate(sc.jobs(RunOptions(duration=100.0)), workers=1)
    assert long[1] == 100.0 and long[0] > short[0] > 0
    legs = RunOptions(duration=10.0, participants=("subject1-rl", "subject2-rl"))
    assert estimate(sc.jobs(legs), workers=2)[0] < estimate(sc.jobs(legs), workers=1)[0]


def test_the_progress_estimate_is_the_pace_so_far():
    assert remaining_text(10.0, 1, 3) == ", about 20 s left"
    assert remaining_text(60.0, 1, 5) == ", about 4 min left"
    assert remaining_text(5.0, 0, 3) == "" and remaining_text(5.0, 3, 3) == ""
    assert duration_text(3.0) == "under 10 s" and duration_text(7200.0) == "about 2.0 h"


def test_a_wide_table_is_split_into_blocks_of_at_most_100_columns(capsys):
    header = ["metric", *(f"participant {i}" for i in range(12)), "paper"]
    text = print_table("t", header, [["RMS error (deg)", *range(12), "2.75 +/- 0.53"]])
    lines = text.splitlines()
    assert max(map(len, lines)) <= 100 and text.count("RMS error (deg)") >= 2
    assert "(continued)" in text and "participant 11" in text and "2.75 +/- 0.53" in text
    narrow = print_table("t", ["a", "b"], [["x", 1.0]])
    assert narrow.splitlines() == ["t", "a  b   ", "-  ----", "x  1.00"]


def test_a_notice_shows_once_within_a_run(caplog):
    log = logging.getLogger("fesmj")
    with caplog.at_level(logging.WARNING, logger="fesmj"):
        with quiet_repeats():
            for _ in range(30):
                log.warning("running the Python step loop: controller 'mine' has no kernel")
        log.warning("running the Python step loop: controller 'mine' has no kernel")
    assert caplog.text.count("has no kernel") == 2  # once in the run, once after it
