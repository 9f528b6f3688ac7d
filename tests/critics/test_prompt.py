"""The few-shot prompt and the parsing of chat answers."""

from __future__ import annotations

import json
import math

import numpy as np
from critics_testlib import PLATE_ACTIONS, plate_query
from hypothesis import given, settings
from hypothesis import strategies as st

from vias.critics import prompt
from vias.critics.base import CriticQuery

A = PLATE_ACTIONS


def parse(text):
    return prompt.parse_values(text, A)


def test_number_keys():
    values, ok = parse('{"1": 0.8, "2": 0.9, "3": 1.0, "4": 0.2, "5": 0.1}')
    assert ok
    np.testing.assert_allclose(values, [0.8, 0.9, 1.0, 0.2, 0.1])


def test_action_text_keys_fences_and_prose():
    text = (
        "Sure! Here are the values:\n```json\n"
        '{"grab the plate": 0.9, "Walk to the kitchencounter": "0.7", "5. walk to the livingroom":'
        " 0.1}\n```\nHope this helps."
    )
    values, ok = parse(text)
    assert ok
    assert values[1] == 0.9 and values[0] == 0.7 and values[4] == 0.1
    assert math.isnan(values[2]) and math.isnan(values[3])


def test_wrapped_object_list_and_entries():
    values, ok = parse('{"q_values": {"1": 0.5, "3": 0.7}}')
    assert ok and values[0] == 0.5 and values[2] == 0.7
    values, ok = parse("[0.1, 0.2, 0.3, 0.4, 0.5]")
    assert ok
    np.testing.assert_allclose(values, [0.1, 0.2, 0.3, 0.4, 0.5])
    values, ok = parse('[{"action": 2, "value": 0.9}, {"action": "open the fridge", "q": 0.2}]')
    assert ok and values[1] == 0.9 and values[3] == 0.2
    values, ok = parse('{"1": {"value": 0.6}}')
    assert ok and values[0] == 0.6


def test_out_of_range_clipped_and_bad_entries_dropped():
    values, ok = parse('{"1": 1.5, "2": -2, "3": "high", "4": null, "5": true, "7": 0.5}')
    assert ok
    assert values[0] == 1.0 and values[1] == 0.0
    assert np.isnan(values[2:]).all()
    values, ok = parse('{"1": "80%"}')
    assert ok and values[0] == 0.8


def test_truncated_object_keeps_complete_pairs():
    values, ok = parse('{"1": 0.9, "2": 0.3, "3": ')
    assert ok and values[0] == 0.9 and values[1] == 0.3 and np.isnan(values[2:]).all()
    values, ok = parse('Answer: {"grab the plate": 0.7, "5": 1e-1, "4": 0.')
    assert ok and values[1] == 0.7 and values[4] == 0.1 and np.isnan(values[3])


def test_unusable_answers():
    for text in [
        "",
        "grab the plate!",
        "{not json}",
        '{"answer": "yes"}',
        "[1, 2]",
        "null",
        '{"1": NaN}',
    ]:
        values, ok = parse(text)
        assert not ok, text
        assert np.isnan(values).all() and len(values) == len(A)


@settings(max_examples=200, deadline=None)
@given(
    st.text(max_size=200)
    | st.dictionaries(st.text(max_size=8), st.floats() | st.text(max_size=5), max_size=6).map(
        json.dumps
    )
)
def test_parse_never_raises(text):
    values, ok = parse(text)
    assert values.shape == (len(A),) and values.dtype == np.float64
    finite = values[np.isfinite(values)]
    assert ((finite >= 0) & (finite <= 1)).all()
    assert ok == bool(np.isfinite(values).any())


def test_score_messages():
    messages = prompt.score_messages(plate_query(), gamma=0.95)
    system = messages[0]["content"]
    assert "Q-value" in system and "discounted" in system and "0.95" in system and "+1" in system
    # three worked examples with valid answers, then the query
    examples = messages[1:-1]
    assert len(examples) == 6
    for user, assistant in zip(examples[::2], examples[1::2], strict=True):
        answer = json.loads(assistant["content"])
        n = user["content"].count("\n") - 2  # lines: observation, header, actions, ask
        assert len(answer) == n
        assert all(0 <= v <= 1 for v in answer.values())
    last = messages[-1]["content"]
    assert last.startswith("Observation: Goal: put the plate")  # goal already in the text
    assert "5. walk to the livingroom" in last and "JSON" in last
    no_goal_in_obs = CriticQuery("turn on the tv", "You are in the kitchen.", ("walk to x",))
    assert prompt.score_messages(no_goal_in_obs)[-1]["content"].startswith("Goal: turn on the tv")


def test_rating_parse_and_messages():
    assert prompt.parse_rating("Good") == 1
    assert prompt.parse_rating("I would say: bad.") == -1
    assert prompt.parse_rating('{"rating": "neutral"}') == 0
    assert prompt.parse_rating("goodness") is None
    assert prompt.parse_rating("") is None
    messages = prompt.rate_messages(plate_query(), "grab the plate")
    assert "good, neutral or bad" in messages[0]["content"]
    assert "grab the plate" in messages[-1]["content"]


def test_yesno_messages_share_a_prefix():
    q = plate_query()
    a, b = (prompt.yesno_messages(q, x)[-1]["content"] for x in A[:2])
    assert a.startswith("Goal: put the plate on the kitchentable.\nAction: ")
    assert A[0] in a and A[1] in b
    q2 = CriticQuery("", q.observation, q.actions)
    assert prompt.goal_text(q2) == "put the plate on the kitchentable"
