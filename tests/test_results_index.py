"""baselines/results/INDEX.md is generated from the run folders and kept current."""

from __future__ import annotations

import json
import shutil

from langgoal_baselines import results_index


def test_the_committed_index_is_what_the_run_folders_give(capsys):
    assert results_index.main(["--check"]) == 0, capsys.readouterr().err


def test_a_run_folder_added_or_extended_makes_the_index_stale(tmp_path, capsys):
    run = tmp_path / "Doom-Compose-v0" / "actrce-gru-60x108-te16-s0"
    shutil.copytree(results_index.RESULTS / "Doom-Compose-v0" / run.name, run)
    assert results_index.main(["--results", str(tmp_path), "--check"]) == 1  # no index yet
    assert results_index.main(["--results", str(tmp_path)]) == 0
    assert results_index.main(["--results", str(tmp_path), "--check"]) == 0
    row = results_index.run_row(run)
    assert row["env"] == "Doom-Compose-v0" and row["label"] == "actrce" and row["light"]
    assert row["path"] == "Doom-Compose-v0/actrce-gru-60x108-te16-s0"
    assert row["target"] == json.loads((run / "config.json").read_text())["total_frames"]
    with (run / "eval.csv").open("a") as f:  # the run went on: its row changes
        f.write(f"{row['frames'] + 50000},1.0,train,240,0.5,20.0\n")
    assert results_index.main(["--results", str(tmp_path), "--check"]) == 1
    assert "is stale" in capsys.readouterr().err
    assert results_index.main(["--results", str(tmp_path / "nowhere")]) == 2


def test_the_index_gives_frames_and_hours_to_each_monitor_level():
    evals = [{"frame": "0", "wall": "30", "split": "train", "success": "0.2"},
             {"frame": "50000", "wall": "1800", "split": "train", "success": "0.5"},  # exactly the level counts
             {"frame": "100000", "wall": "3600", "split": "test", "success": "0.95"},  # another split does not
             {"frame": "1250000", "wall": "36000", "split": "train", "success": "0.91"}]
    assert results_index.first_reach(evals, 0.5) == (50000, 1800.0)
    assert results_index.first_reach(evals, 0.75) == (1250000, 36000.0)
    assert results_index.first_reach(evals[:3], 0.9) is None
    row = "|".join(results_index._reach_cell(results_index.first_reach(evals, x)) for x in results_index.THRESHOLDS)
    assert row == "50k, 0.5 h|1.25M, 10.0 h|1.25M, 10.0 h"
    index = results_index.render(results_index.rows())
    assert "| to 0.5 | to 0.75 | to 0.9 |" in index
