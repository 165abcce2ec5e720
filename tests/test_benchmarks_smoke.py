"""A fast smoke run of benchmarks/bench.py: it runs and reports finite positive numbers.

Timings are never asserted (the machine may be shared); only that the table and the
JSON have every key with finite positive values.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks import bench  # noqa: E402

COST_KEYS = ("seconds", "seconds_min", "aba_ratio", "aba_ratio_min_over_min", "aba_seconds")


def positive(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and value > 0


def test_quick_benchmark_writes_table_and_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert bench.main(["--quick", "--json", str(out), "--t-final", "1.5"]) == 0
    printed = capsys.readouterr().out
    for text in ("forward_dynamics", "partial_linearization", "closed-loop RHS",
                 "Reference run", "aba-equivalents", "max CM error vs tight"):  # fmt: skip
        assert text in printed, text

    result = json.loads(out.read_text())
    assert result["quick"] is True
    (row,) = result["per_call"]
    assert row["N"] == 4 and row["path"] in ("scalar", "numpy")
    assert positive(row["aba_seconds"])
    for name in ("forward_dynamics", "partial_linearization", "rhs"):
        for key in COST_KEYS:
            assert positive(row[name][key]), (name, key)

    (prof,) = result["profile"]
    assert prof["N"] == 4 and positive(prof["rhs_seconds"]) and positive(prof["aba_seconds"])
    assert all(math.isfinite(p["seconds"]) for p in prof["pieces"].values())
    for name in ("pin.crba", "pin.nonLinearEffects", "friction (closed form)"):
        assert positive(prof["pieces"][name]["seconds"]), name

    run = result["reference_run"]
    for key in ("wall_s", "integration_wall_s", "rhs_evaluations", "evaluations_per_simulated_s",
                "aba_seconds", "aba_equivalents", "max_cm_error_vs_tight_m"):  # fmt: skip
        assert positive(run[key]), key
    assert run["t_final_s"] == 1.5
    assert run["max_cm_error_vs_tight_m"] < 1e-3
    assert result["defaults"]["method"] == run["solver"]["method"]
