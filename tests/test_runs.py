"""The run layer's pure parts: choosing each trial's best policy, the final statistic."""

import numpy as np

from rcnjax.runs import final_eval_return, no_best, pick_best


def row(trial, generation, eval_return):
    return {"trial": trial, "generation": generation, "eval_return": eval_return}


def test_pick_best_takes_the_current_policy_only_for_trials_that_improved():
    policy = lambda value: (lambda: {"params": np.array([[value], [value + 1], [value + 2]])})
    best, improved = pick_best(no_best(3), [row(0, 1, 5.0), row(1, 1, None), row(2, 1, -1.0)], policy(10))
    assert improved == [0, 2]
    np.testing.assert_array_equal(best.eval_return, [5.0, -np.inf, -1.0])
    assert best.generation == [1, 0, 1]
    best, improved = pick_best(best, [row(0, 2, 4.0), row(1, 2, 7.0), row(2, 2, 0.0)], policy(20))
    assert improved == [1, 2] and best.generation == [1, 2, 2]
    np.testing.assert_array_equal(best.policy["params"][:, 0], [10, 21, 22])


def test_pick_best_reads_no_policy_when_nothing_improved():
    def unread():
        raise AssertionError("read")

    start = no_best(1)
    assert pick_best(start, [row(0, 1, None)], unread) == (start, [])


def test_final_eval_return_is_the_mean_of_the_median_trials_last_evaluations():
    rows = [row(t, 1, float(t)) for t in range(4)] + [row(t, 2, float(10 * t)) for t in range(4)] + [row(0, 3, "")]
    assert final_eval_return(rows) == 15.0  # last: 0, 10, 20, 30 -> the middle two
    assert final_eval_return([row(0, 1, "")]) is None
