"""A fast smoke run of benchmarks/bench.py: it runs and reports finite numbers.

Timings are never asserted (the machine may be shared); only that the table and the
JSON have every key, with finite (mostly positive) values.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks import bench  # noqa: E402

COST_KEYS = ("seconds", "seconds_min", "aba_ratio", "aba_ratio_min_over_min", "aba_seconds")
FIRST_CALL_KEYS = (
    "subprocess_wall_s",
    "import_s",
    "first_forward_dynamics_s",
    "first_control_s",
    "in_process_s",
)


def positive(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and value > 0


def finite(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


@pytest.mark.slow
def test_quick_benchmark_writes_table_and_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert bench.main(["--quick", "--json", str(out), "--t-final", "1.5"]) == 0
    printed = capsys.readouterr().out
    for text in (
        "| N  | aba [us] | forward_dynamics [aba] | dynamics_terms [aba] | closed-loop RHS [aba] |",
        "Per environment",
        "Reference run",
        "max CM error vs tight",
        "Sweep:",
        "cold numba cache",
        "simulate --design paper",
        "read-only NUMBA_CACHE_DIR",
        "Targets:",
    ):
        assert text in printed, text
    for gone in ("scalar", "SCALAR_MAX_LINKS", "factored_linearization", "partial_linearization"):
        assert gone not in printed, gone

    result = json.loads(out.read_text())
    assert result["quick"] is True
    (row,) = result["per_call"]
    assert row["N"] == 4 and row["environment"] == "viscous"
    assert positive(row["aba_seconds"])
    for name in ("forward_dynamics", "dynamics_terms", "rhs", "rhs_separate_model"):
        for key in COST_KEYS:
            assert positive(row[name][key]), (name, key)

    envs = {(r["environment"], r["N"]): r for r in result["environments"]}
    assert set(envs) == {("viscous", 4), ("coulomb", 4), ("water_current", 4)}
    for r in envs.values():
        for name in ("forward_dynamics", "rhs"):
            assert positive(r[name]["aba_ratio"]), (r["environment"], name)

    (prof,) = result["profile"]
    assert prof["N"] == 4 and positive(prof["rhs_seconds"]) and positive(prof["aba_seconds"])
    assert all(finite(p["seconds"]) for p in prof["pieces"].values())
    parts = sum(p["seconds"] for p in prof["pieces"].values())
    assert math.isclose(parts, prof["rhs_seconds"], rel_tol=1e-9)  # the parts add up
    for name in bench.DETAILS:  # Pinocchio's two calls, the kernels and the law
        assert positive(prof["details"][name]["seconds"]), name

    (load,) = result["loading"]  # N = 100 in the quick mode
    assert load["N"] == 100 and positive(load["build_snake_chain_s"]) and positive(load["snake_s"])
    assert positive(load["data_s"]) and positive(load["data_gib"])

    run = result["reference_run"]
    for key in (
        "wall_s",
        "integration_wall_s",
        "rhs_evaluations",
        "evaluations_per_simulated_s",
        "aba_seconds",
        "aba_equivalents",
        "integration_aba_equivalents",
        "max_cm_error_vs_tight_m",
    ):
        assert positive(run[key]), key
    assert run["t_final_s"] == 1.5
    assert positive(run["rhs_share_of_integration_estimate"])
    assert finite(run["solver_overhead_per_rhs_s_estimate"])
    assert run["max_cm_error_vs_tight_m"] < 1e-3
    assert result["defaults"]["method"] == run["solver"]["method"]

    sweep = result["sweep"]
    assert sweep["n_runs"] == 4 and sweep["t_final_s"] == 2.0 and sweep["n_workers"] == 2
    for key in ("wall_s", "runs_per_s", "sum_run_wall_s", "median_run_wall_s"):
        assert positive(sweep[key]), key
    assert sum(sweep["status_counts"].values()) == 4

    st = result["startup"]
    for name in ("cold_cache", "warm_cache"):
        entry = st[name]
        assert entry["returncode"] == 0 and entry["correct"] is True, (name, entry["stderr"])
        for key in FIRST_CALL_KEYS:
            assert positive(entry[key]), (name, key)
    assert st["cold_cache"]["cache_misses"] > 0  # it compiled: the cache really was cold
    assert st["warm_cache"]["cache_misses"] == 0
    # the read-only case and the CLI are reported, whatever they do
    ro = st["readonly_cache"]
    assert isinstance(ro["ok"], bool) and isinstance(ro["ran_as"], str)
    assert isinstance(ro["stderr"], list) and positive(ro["subprocess_wall_s"])
    cli = st["warm_cli_simulate"]
    assert isinstance(cli["ok"], bool)
    assert positive(cli["wall_s"]) if cli["ok"] else isinstance(cli["error"], str)

    assert set(result["targets"]) == set(bench.TARGETS)
    assert positive(result["targets"]["rhs_aba_ratio_N4"]["value"])
    assert result["targets"]["rhs_aba_ratio_N64"]["value"] is None  # not measured in --quick


@pytest.mark.slow
def test_quick_contact_benchmark_reports_both_lcps_and_the_preset(tmp_path, capsys):
    from benchmarks import bench_contact

    out = tmp_path / "contact.json"
    assert bench_contact.main(["--quick", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| m | aba [us] | flow LCP [aba]" in printed
    assert "liljeback2010-structured for 0.02 s: ok" in printed
    result = json.loads(out.read_text())
    assert [row["m"] for row in result["lcp"]] == list(bench_contact.CONTACTS)
    for row in result["lcp"]:
        for name in ("flow_lcp", "flow_lcp_p_matrix_test", "impact_lcp"):
            for key in COST_KEYS:
                assert positive(row[name][key]), (row["m"], name, key)
    run = result["run"]
    assert run["status"] == "ok" and run["reached_t_s"] == 0.02
    assert positive(run["wall_s"]) and isinstance(run["n_rhs"], int) and run["n_rhs"] > 0


@pytest.mark.slow
def test_pinocchio_called_from_compiled_code_gives_the_bindings_bits(tmp_path):
    """benchmarks/bench_pin_native.py builds its shim against the pin wheel and checks M and
    nle against pin.crba and pin.nonLinearEffects to the bit (200 random states)."""
    import shutil

    from benchmarks import bench_pin_native

    prefix = bench_pin_native._prefix()
    if not (prefix / "include" / "eigen3" / "Eigen" / "Core").is_file():
        pytest.skip("Eigen's headers are not installed (pip install cmeel-eigen: the test extra)")
    if shutil.which("g++") is None:
        pytest.skip("no g++ to build the shim")
    out = tmp_path / "native.json"
    assert bench_pin_native.main(["--designs", "paper", "--rounds", "3", "--json", str(out)]) == 0
    (row,) = json.loads(out.read_text())
    assert row["design"] == "paper" and row["n_links"] == 4
    assert row["max_abs_difference"] == 0.0
    for key in ("aba_us", "binding_us", "compiled_us", "binding_aba", "compiled_aba"):
        assert positive(row[key]), key
