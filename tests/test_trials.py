"""The paper's statistic across trials, against values computed by hand."""

import pytest

from rcnjax.trials import median_trials_mean, summarize


def test_mean_of_the_five_median_trials_of_ten():
    # Sorted: 1 2 3 4 5 6 7 8 9 100 -> the 3rd to 7th lowest are 3 4 5 6 7, mean 5.
    assert median_trials_mean([9, 1, 100, 3, 5, 2, 8, 4, 7, 6]) == 5.0


@pytest.mark.parametrize("values, expected", [
    ([7.0], 7.0),                    # one trial: itself
    ([1.0, 3.0], 1.0),               # ceil(2/2) = 1 kept, none dropped below: the lower
    ([1.0, 2.0, 30.0], 1.5),         # 2 kept: 1 and 2
    ([10.0, 0.0, 4.0, 6.0], 5.0),    # 2 kept of 0 4 6 10: 4 and 6
    ([5.0, 1.0, 2.0, 3.0, 4.0], 3.0),  # 3 kept of 1..5: 2 3 4
])
def test_median_trials_mean_small_counts(values, expected):
    assert median_trials_mean(values) == pytest.approx(expected)


def test_summary_per_evaluated_generation():
    rows = [
        {"generation": 1, "trial": 0, "timesteps": 100, "eval_return": 1.0},
        {"generation": 1, "trial": 1, "timesteps": 120, "eval_return": 3.0},
        {"generation": 1, "trial": 2, "timesteps": 110, "eval_return": 8.0},
        {"generation": 1, "trial": 3, "timesteps": 130, "eval_return": 4.0},
        {"generation": 2, "trial": 0, "timesteps": 200, "eval_return": None},  # not evaluated
    ]
    (row,) = summarize(rows)
    assert row["generation"] == 1 and row["trials"] == 4 and row["timesteps"] == 115
    assert row["eval_return_median_trials"] == pytest.approx(3.5)  # 3 and 4 of 1 3 4 8
    assert row["eval_return_mean"] == pytest.approx(4.0)
    assert row["eval_return_median"] == pytest.approx(3.5)
    assert row["eval_return_q25"] == pytest.approx(2.5) and row["eval_return_q75"] == pytest.approx(5.0)
