"""benchmarks/grid_acceptance.py: the paper grid's acceptance checks, at and around their bars."""

from __future__ import annotations

from experiments_testlib import load_benchmark


def _checks():
    return load_benchmark("grid_acceptance").checks


def test_a_mean_exactly_at_the_bar_in_counts_passes_though_the_csv_rounds_it():
    checks = _checks()
    # 243 of 270 episodes over 9 seeds of 30, read back from metrics.csv's 6 decimals
    finals = [0.866667, 0.866667, 0.9, 0.933333, 0.933333, 0.933333, 0.866667, 0.966667,
              0.833333]
    final = sum(finals) / len(finals)
    assert final < 0.9
    assert checks("oracle:0.1", final, 0.9, 0.1, 0.2)[0] == "final >= 0.9 ok"
    assert checks("oracle:0.1", 0.8966, 0.9, 0.1, 0.2)[0] == "final >= 0.9 FAIL"


def test_each_critic_gets_its_checks():
    checks = _checks()
    assert checks("minilm", 0.5, 0.30, 0.32, 0.0) == ["AUC >= TDQN - 0.05 ok", "AUC >= TDQN FAIL"]
    assert checks("random", 0.5, 0.20, 0.26, 0.0) == ["AUC >= TDQN - 0.05 FAIL"]
    assert checks("oracle:0.05", 0.90, 0.9, 0.1, 0.83) == [
        "final >= 0.95 or greedy + 0.05 ok", "AUC >= TDQN ok"]
    assert checks("oracle:0.05", 0.86, 0.9, 0.1, 0.83)[0] == "final >= 0.95 or greedy + 0.05 FAIL"
