"""The embedded sentence-embedding critic (runs the real model, offline)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from critics_testlib import PLATE_ACTIONS, plate_query

from vias.critics import CriticQuery, make_critic


def test_values_shape_range_and_goal_relevance(minilm):
    q = plate_query(actions=(*PLATE_ACTIONS, "grab the book", "walk to the bathroom"))
    (v,) = minilm.score([q])
    assert v.dtype == np.float64 and v.shape == (7,)
    assert ((v >= 0.05 - 1e-9) & (v <= 0.95 + 1e-9)).all()
    value = dict(zip(q.actions, v, strict=True))
    assert value["put the plate on the kitchentable"] == pytest.approx(0.95)
    assert value["grab the plate"] > value["grab the book"]
    assert value["grab the plate"] > value["walk to the bathroom"]
    assert minilm.is_language_model and minilm.name == "minilm"


def test_tv_goal(minilm):
    q = CriticQuery(
        "turn on the tv",
        "Goal: turn on the tv. Obs: You are in the livingroom. You see a tv (off), a sofa.",
        ("walk to the sofa", "switch on the tv", "grab the book", "walk to the kitchen"),
    )
    (v,) = minilm.score([q])
    assert int(np.argmax(v)) == 1


def test_batch_equals_single_and_distractors_do_not_change_values(minilm):
    queries = [plate_query(), plate_query(goal="turn on the tv"), plate_query(actions=())]
    batch = minilm.score(queries)
    for q, b in zip(queries, batch, strict=True):
        np.testing.assert_allclose(minilm.score([q])[0], b, atol=1e-6)
    assert batch[2].shape == (0,)
    more = plate_query(actions=(*PLATE_ACTIONS, "walk to the garage"))
    np.testing.assert_allclose(minilm.score([more])[0][:5], batch[0], atol=1e-6)


def test_goal_from_observation_when_goal_empty(minilm):
    (a,) = minilm.score([plate_query()])
    (b,) = minilm.score([plate_query(goal="")])
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_embedding_cache_and_one_encoder_call(minilm, monkeypatch):
    calls = []
    encode = minilm.encoder.encode

    def counting(texts):
        calls.append(list(texts))
        return encode(texts)

    monkeypatch.setattr(minilm.encoder, "encode", counting)
    fresh = [
        plate_query(
            goal=f"put the cup number {i} on the kitchentable",
            actions=(f"grab the cup number {i}", "walk to the livingroom"),
        )
        for i in range(3)
    ]
    minilm.score(fresh)
    assert len(calls) == 1  # every new text of every query in one call
    assert len(calls[0]) == len(set(calls[0]))
    minilm.score(fresh)
    assert len(calls) == 1  # all texts cached in memory


def test_matches_reference_embeddings(minilm):
    # computed once with sentence-transformers' SentenceTransformer on the same model files
    e = minilm.encoder.encode(
        ["grab the plate", "put the plate on the kitchentable", "walk to the livingroom"]
    )
    np.testing.assert_allclose(
        e[0][:6], [-0.04335, 0.11752, -0.01353, -0.02521, -0.01727, 0.01274], atol=2e-5
    )
    np.testing.assert_allclose(np.linalg.norm(e, axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(
        [e[0] @ e[1], e[0] @ e[2], e[1] @ e[2]], [0.647844, 0.203155, 0.161165], atol=1e-5
    )


@pytest.mark.slow
def test_matches_sentence_transformers(minilm):
    st = pytest.importorskip("sentence_transformers")
    from vias.critics.minilm import minilm_model_dir

    texts = ["grab the plate", "Goal: put the plate on the kitchentable. Obs: a long text " * 5]
    reference = st.SentenceTransformer(str(minilm_model_dir()), device="cpu").encode(
        texts, normalize_embeddings=True
    )
    np.testing.assert_allclose(minilm.encoder.encode(texts), reference, atol=1e-5)


def test_formula_options_change_prompt_version():
    from vias.critics.minilm import MiniLMCritic

    a, b = MiniLMCritic(), MiniLMCritic(tau=0.2)
    assert a.prompt_version != b.prompt_version
    sims = np.array([0.9, 0.8, 0.5])
    np.testing.assert_allclose(
        a.values_from_similarity(sims), 0.05 + 0.9 * np.exp((sims - 0.9) / 0.1)
    )
    with pytest.raises(ValueError):
        MiniLMCritic(tau=0)


def test_speed_cached_and_through_make_critic(minilm, tmp_path):
    queries = [plate_query(goal=f"put the plate {i} on the kitchentable") for i in range(20)]
    minilm.score(queries)
    start = time.perf_counter()
    minilm.score(queries)
    assert (time.perf_counter() - start) / 20 < 0.01  # embeddings cached: well under 10 ms
    critic = make_critic("minilm", cache_path=tmp_path / "c.sqlite")
    critic.score(queries[:3])
    critic.score(queries[:3])
    assert critic.stats.hits == 3 and critic.stats.misses == 3
    critic.close()
