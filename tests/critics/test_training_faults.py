"""A critic that fails during training never crashes the run (real HTTP, scripted faults)."""

import itertools
import json
import random

from critics_testlib import Reply, chat_body

from vias.critics.openai_compat import OpenAICritic
from vias.train.folder import RunFolder
from vias.train.loop import Trainer


def test_a_failing_critic_leaves_f_unknown_and_the_run_goes_on(fault_server, tmp_path, tiny):
    faults = itertools.cycle([
        Reply(500, {"error": {"message": "overloaded"}}),
        Reply(200, "<html>not json</html>"),
        Reply(200, chat_body(json.dumps({"1": 0.9, "2": 0.2}))),
        Reply(429, {"error": {"message": "slow down"}}, headers={"Retry-After": "0"}),
        Reply(200, b'{"choices": [{"mess', truncate=True),
    ])
    fault_server.default = lambda body: next(faults)
    critic = OpenAICritic("test-model", base_url=fault_server.url, max_retries=1,
                          timeout_s=2.0, sleep=lambda s: None, rng=random.Random(0))
    config = tiny(method="tdqn-vias", critic="openai:test-model", steps=120, eval_every=60)
    config.shaping.vis_observations = 6
    trainer = Trainer(config, tmp_path / "run", quiet=True, critic=critic)
    result = trainer.run()
    assert result.finished
    rows = RunFolder(tmp_path / "run").read_metrics()
    assert [int(r["step"]) for r in rows] == [0, 60, 120]
    stats = result.critic_stats
    assert stats["failures"] > 0 and stats["queries"] > stats["failures"]
    assert int(rows[-1]["critic_failures"]) == stats["failures"]
    f = [t.f for t in trainer.replay.storage.items]
    assert any(v != v for v in f)  # NaN: asked but failed, or not asked
    assert any(v == v for v in f)  # some answers did arrive
    assert "sk-" not in (tmp_path / "run" / "config.json").read_text()
