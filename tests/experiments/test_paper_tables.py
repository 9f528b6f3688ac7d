"""benchmarks/paper_tables.py: the README's grid tables arranged from a report's summary."""

from __future__ import annotations

import json

from experiments_testlib import load_benchmark


def _group(method, critic, auc, final, to_09=None, seeds=(0, 1)):
    return {"task": "setup-table", "method": method, "critic": critic, "variant": {},
            "seeds": list(seeds), "auc": auc, "final_mean": final, "final_std": 0.1,
            "steps_to": {"0.5": 0.0, "0.9": to_09}}


def test_tables_and_the_rank_of_vias(tmp_path, capsys):
    groups = [_group("tdqn", None, 0.40, 0.80), _group("tdqn-rs", "minilm", 0.50, 0.70),
              _group("tdqn-vis", "minilm", 0.55, 0.85), _group("tdqn-vas", "minilm", 0.70, 0.90),
              _group("tdqn-vias", "minilm", 0.60, 0.95, to_09=12000.0),
              _group("tdqn-vias", "oracle:0.05", 1.0, 1.0, to_09=0.0)]
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"sections": [{"groups": groups}]}))
    assert load_benchmark("paper_tables").main([str(summary)]) == 0
    out = capsys.readouterr().out
    assert "| TDQN+VIAS, minilm | 2, 0.60, 0.95 ± 0.10, 12,000 |" in out
    assert "| TDQN, none" not in out and "| TDQN | 2, 0.40, 0.80 ± 0.10, never |" in out
    # Table 2: ours beside the paper's three models
    paper = "1.00 ± 0.00 | 1.00 ± 0.00 | 1.00 ± 0.00"
    assert f"| Setup Table | 0.95 ± 0.10 | 1.00 ± 0.10 | {paper} |" in out
    assert "Setup Table, auc: TDQN+VIAS ranks 2 of 5 (TDQN+VAS 0.70, TDQN+VIAS 0.60" in out
    assert "Setup Table, final_mean: TDQN+VIAS ranks 1 of 5" in out


def test_an_unfinished_method_is_named_not_ranked(tmp_path, capsys):
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"sections": [{"groups": [_group("tdqn", None, 0.4, 0.8)]}]}))
    assert load_benchmark("paper_tables").main([str(summary)]) == 0
    assert "Setup Table: not every one of the five methods has finished" in capsys.readouterr().out
