"""The task survey behind `vias tasks`: what a random policy finds, and the task's sizes."""

from __future__ import annotations

import pytest

from vias.home.survey import format_surveys, survey_task
from vias.home.tasks import PAPER, get_task


def test_a_survey_counts_what_its_episodes_met():
    survey = survey_task("setup-table", PAPER, episodes=30, seed=4)
    lengths = [get_task("setup-table").sample(4 + k, "train", protocol=PAPER).optimal_length
               for k in range(30)]
    assert (survey.optimal_min, survey.optimal_max) == (min(lengths), max(lengths))
    assert survey.optimal_mean == pytest.approx(sum(lengths) / 30)
    assert survey.step_limit_mean == get_task("setup-table").variant(PAPER).step_limit
    assert 0.0 <= survey.random_success <= 1.0
    assert survey.distinct_goals <= 30 and survey.distinct_observations >= 30
    assert survey.admissible_mean > 1


def test_a_survey_is_deterministic_and_depends_on_its_seed():
    first = survey_task("prepare-food", PAPER, episodes=20, seed=0)
    assert survey_task("prepare-food", PAPER, episodes=20, seed=0) == first
    assert survey_task("prepare-food", PAPER, episodes=20, seed=100) != first


def test_random_exploration_finds_setup_tables_reward_under_the_paper_protocol():
    """The calibration's point: the sparse reward of the easiest task is within reach of
    exploration (measured about 5% of random episodes; 200 episodes make 0 unlikely)."""
    assert survey_task("setup-table", PAPER, episodes=200).random_success > 0.01


def test_the_table_has_a_row_per_survey():
    surveys = [survey_task("turn-on-tv", protocol, episodes=5) for protocol in ("paper",
                                                                              "heldout")]
    table = format_surveys(surveys).splitlines()
    assert len(table) == 4 and "| Turn on TV | paper |" in table[2]
    assert "| Turn on TV | heldout |" in table[3]


def test_a_survey_needs_an_episode():
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        survey_task("setup-table", episodes=0)
