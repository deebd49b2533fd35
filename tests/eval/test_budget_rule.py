"""The budget rule (pixer_cv.eval.budget_rule), one test per clause, on hand-made tables."""
import pytest

from pixer_cv.eval.budget_rule import CONTROLS, Decision, Evidence, best_control, choose, one_default


def st(mean, lo, hi):
    return {"mean": mean, "interval": [lo, hi]}


# --- clause 1: the best control, on training rows only -------------------------------------

def test_best_control_lowest_training_statistic():
    assert best_control({"ssc": 0.05, "quadtree": -0.01, "autogrid": 0.02}) == "quadtree"


def test_best_control_spread_is_zero_and_wins_when_others_are_positive():
    assert best_control({"ssc": 0.07, "quadtree": 0.05, "autogrid": 0.03}) == "spread"


def test_best_control_ties_go_by_the_declared_order():
    # autogrid and ssc tie at -0.02: ssc comes first in CONTROLS
    assert CONTROLS == ("spread", "ssc", "quadtree", "autogrid")
    assert best_control({"ssc": -0.02, "quadtree": 0.0, "autogrid": -0.02}) == "ssc"
    # spread (0) ties with quadtree (0.0): spread first
    assert best_control({"ssc": 0.1, "quadtree": 0.0, "autogrid": 0.1}) == "spread"


def test_best_control_refuses_a_missing_control_and_no_controls():
    with pytest.raises(ValueError, match="'autogrid' has no training statistic"):
        best_control({"ssc": 0.1, "quadtree": 0.0})
    with pytest.raises(ValueError, match="^best_control needs at least one control$"):
        best_control({}, controls=())
    # spread's own statistic is read when given (it is 0 by definition in the report)
    assert best_control({"spread": 0.5, "ssc": 0.1, "quadtree": 0.2, "autogrid": 0.3}) == "ssc"


def test_best_control_ignores_what_is_not_a_control():
    # a candidate with a better training statistic is not a control: it cannot be C
    assert best_control({"ssc": 0.1, "quadtree": 0.1, "autogrid": 0.1, "pixer": -0.5}) == "spread"


# --- clause 2: the lowest candidate, or none (no fall-through) -----------------------------

def test_choose_a_resolved_winner():
    d = choose("spread", {"a": Evidence(st(-0.05, -0.08, -0.02), {"kitti": st(-0.04, -0.09, 0.01)}, True),
                          "b": Evidence(st(-0.01, -0.03, 0.01), {}, True)})
    assert d == Decision("a", "a", d.reason)
    assert d.reason == "a is below spread (-0.050 [-0.080, -0.020]) and passes the provisos"


def test_choose_not_below_the_control_keeps_the_control():
    d = choose("autogrid", {"a": Evidence(st(0.0, -0.02, 0.02), {}, True),
                            "b": Evidence(st(0.03, 0.01, 0.05), {}, True)})
    assert (d.choice, d.top) == ("autogrid", "a")
    assert d.reason == "the lowest candidate, a, is not below autogrid (+0.000): autogrid"


def test_choose_dev_harm_is_no_fall_through():
    # a is lowest but its desk row is worse beyond its interval; b would pass — still C
    cands = {"a": Evidence(st(-0.06, -0.09, -0.03), {"kitti": st(-0.1, -0.2, -0.05),
                                                      "desk": st(0.1, 0.001, 0.2)}, True),
             "b": Evidence(st(-0.05, -0.08, -0.02), {"desk": st(0.0, -0.1, 0.1)}, True)}
    d = choose("spread", cands)
    assert (d.choice, d.top) == ("spread", "a")
    assert d.reason == "a is worse than spread beyond its interval on desk: spread (no fall-through)"


def test_choose_names_every_harmed_dev_row():
    d = choose("spread", {"a": Evidence(st(-0.06, -0.09, -0.03), {"kitti": st(0.1, 0.01, 0.2),
                                                                  "desk": st(0.1, 0.001, 0.2)}, True)})
    assert d.reason == "a is worse than spread beyond its interval on desk, kitti: spread (no fall-through)"


def test_choose_a_point_interval_is_an_interval():
    d = choose("spread", {"a": Evidence(st(-0.05, -0.05, -0.05), {}, True)})
    assert d.choice == "a"


def test_choose_dev_lower_bound_exactly_zero_is_not_harm():
    d = choose("spread", {"a": Evidence(st(-0.06, -0.09, -0.03), {"desk": st(0.1, 0.0, 0.2)}, True)})
    assert d.choice == "a"


def test_choose_count_rows_unmeasured_or_failing():
    d = choose("spread", {"a": Evidence(st(-0.06, -0.09, -0.03), {}, None)})
    assert (d.choice, d.top) == ("spread", "a")
    assert d.reason == "a's count rows were not run, so it cannot pass the no-harm bar: spread (no fall-through)"
    d = choose("spread", {"a": Evidence(st(-0.06, -0.09, -0.03), {}, False)})
    assert (d.choice, d.top) == ("spread", "a")
    assert d.reason == "a's count rows are outside the no-harm bar: spread (no fall-through)"


def test_choose_ties_between_candidates_go_by_the_given_order():
    cands = {"b": Evidence(st(-0.05, -0.08, -0.02), {}, True), "a": Evidence(st(-0.05, -0.07, -0.01), {}, True)}
    assert choose("spread", cands).top == "b"


def test_choose_control_as_candidate_is_refused_and_no_candidates_keep_it():
    with pytest.raises(ValueError, match="cannot also be a candidate"):
        choose("spread", {"spread": Evidence(st(0, 0, 0))})
    assert choose("ssc", {}) == Decision("ssc", None, "no candidate: ssc")


def test_choose_refuses_a_reversed_interval():
    with pytest.raises(ValueError, match="lo ≤ hi"):
        choose("spread", {"a": Evidence(st(-0.05, 0.01, -0.02), {}, True)})


# --- clause 3: overlapping intervals -> the cheaper by measured ms ------------------------

def test_choose_overlap_the_cheaper_wins():
    ev = {"a": Evidence(st(-0.02, -0.05, 0.01), {}, True)}
    d = choose("spread", ev, {"a": 9.0, "spread": 3.5})
    assert (d.choice, d.top) == ("spread", "a")
    assert d.reason == "a's interval includes 0 ([-0.050, +0.010]): the cheaper, spread (9.0 vs 3.5 ms a frame)"
    assert choose("spread", ev, {"a": 3.0, "spread": 3.5}).choice == "a"


def test_choose_overlap_equal_cost_keeps_the_control():
    ev = {"a": Evidence(st(-0.02, -0.05, 0.0), {}, True)}  # hi == 0: includes 0
    assert choose("spread", ev, {"a": 3.5, "spread": 3.5}).choice == "spread"


def test_choose_overlap_unmeasured_cost_keeps_the_control():
    ev = {"a": Evidence(st(-0.02, -0.05, 0.01), {}, True)}
    d = choose("spread", ev, {"a": 1.0})
    assert (d.choice, d.top) == ("spread", "a")
    assert d.reason == "a's interval includes 0 and the costs are not both measured: spread"


# --- clause 4: the one default (amended step 5) -------------------------------------------

def test_one_default_same_choice_everywhere():
    assert one_default({"full/ransac": "spread", "300/ransac": "spread"}) == (
        "spread", "One default serves every cell run: spread is the choice in all 2.")


def test_serves_boundaries():
    from pixer_cv.eval.budget_rule import SERVE_MARGIN, serves

    assert SERVE_MARGIN == 0.02
    assert serves(st(0.0, -0.01, 0.02), {"desk": st(0.1, 0.0, 0.2)})       # on both bounds
    assert not serves(st(0.0, -0.01, 0.0201), {})                          # upper bound past +0.02
    assert not serves(st(-0.1, -0.2, 0.0), {"desk": st(0.1, 0.001, 0.2)})  # a dev row worse


def test_one_default_a_candidate_serving_every_cell():
    choices = {"full/ransac": "spread", "300/ransac": "autogrid", "150/usac": "autogrid"}
    ok = Evidence(st(0.0, -0.02, 0.01), {"kitti": st(0.0, -0.1, 0.1)})
    vs = {"autogrid32": {"full/ransac": ok, "300/ransac": ok, "150/usac": ok}}
    assert one_default(choices, vs) == ("autogrid32", (
        "The choices differ (autogrid, spread); autogrid32 serves every one of the 3 cells run (upper "
        "bound vs each cell's choice ≤ +0.02, no dev row worse): it is the default."))


def test_one_default_the_cheaper_of_two_serving_and_a_choice_serves_itself():
    choices = {"full/ransac": "spread", "300/ransac": "autogrid"}
    ok = Evidence(st(0.0, -0.02, 0.01))
    vs = {"b": {"full/ransac": ok, "300/ransac": ok}, "spread": {"300/ransac": ok}}
    policy, sentence = one_default(choices, vs, {"b": 5.0, "spread": 4.0})
    assert policy == "spread" and sentence.endswith("cells run (upper bound vs each cell's choice ≤ +0.02, "
                                                    "no dev row worse), the cheapest of b, spread: it is the default.")
    assert one_default(choices, vs, {"b": 3.0, "spread": 4.0})[0] == "b"
    assert one_default(choices, vs, {"b": 3.0})[0] == "b"      # an unmeasured cost comes last
    assert one_default(choices, vs)[0] == "b"                  # none measured: by name


def test_one_default_falls_back_to_the_full_ransac_choice():
    choices = {"full/ransac": "spread", "300/ransac": "autogrid", "150/ransac": "autogrid"}
    worse = Evidence(st(0.01, -0.01, 0.05))
    missing_cell = {"autogrid32": {"full/ransac": Evidence(st(0, -0.01, 0.01)), "300/ransac": Evidence(st(0, -0.01, 0.01))}}
    assert one_default(choices, {"autogrid32": {c: worse for c in choices}}) == ("spread", (
        "The choices differ (autogrid, spread) and no candidate serves every cell: the default is the "
        "full/ransac choice, spread, which is not the choice at 150/ransac, 300/ransac."))
    assert one_default(choices, missing_cell)[0] == "spread"   # a cell without evidence is not served
    policy, sentence = one_default({"300/ransac": "autogrid", "full/usac": "spread"})
    assert policy is None and sentence == ("The choices differ (autogrid, spread), no candidate serves every "
                                           "cell and the full/ransac cell was not run: no default can be named.")


def test_one_default_no_cells():
    assert one_default({}) == (None, "No cell was run: no default can be named.")


# --- the count rows' no-harm bar ------------------------------------------------------------

def seeds(*pairs, short=0):
    return [{"rmse_m": a, "rpe_rot_deg": r, "short_frames": short} for a, r in pairs]


def test_count_row_bar_boundaries():
    from pixer_cv.eval.budget_rule import ATE_BAR, BROKEN, RPE_BAR, count_row_ok

    assert (ATE_BAR, RPE_BAR, BROKEN) == (1.10, 1.05, 3.0)
    bare = seeds((1.0, 1.0), (2.0, 2.0), (3.0, 4.0))  # medians: ATE 2.0, RPE 2.0
    assert count_row_ok(bare, seeds((1.0, 1.0), (2.2, 2.1), (3.0, 4.0)))       # 1.10 ×, 1.05 ×: on the bar
    assert not count_row_ok(bare, seeds((1.0, 1.0), (2.21, 2.0), (3.0, 4.0)))  # ATE 1.105 ×
    assert not count_row_ok(bare, seeds((1.0, 1.0), (2.0, 2.11), (3.0, 4.0)))  # RPE 1.055 ×
    # a broken seed: 3.01 > 3 × 1.0, though the medians are fine (ATE 2.0 vs 2.0)
    bare2 = seeds((1.0, 1.0), (2.0, 2.0), (2.0, 2.0))
    assert not count_row_ok(bare2, seeds((3.01, 1.0), (1.0, 2.0), (2.0, 2.0)))
    assert count_row_ok(bare2, seeds((3.0, 1.0), (1.0, 2.0), (2.0, 2.0)))     # exactly 3 ×: not broken
    # short frames: more than bare's is harm, as many is not
    assert not count_row_ok(seeds((1, 1), (1, 1), short=1), seeds((1, 1), (1, 1), short=2))
    assert count_row_ok(seeds((1, 1), (1, 1), short=2), seeds((1, 1), (1, 1), short=1))
    # an even number of seeds: the median is the mean of the middle two
    assert count_row_ok(seeds((1.0, 1.0), (3.0, 1.0)), seeds((1.0, 1.0), (3.4, 1.0)))      # 2.2 / 2.0
    assert not count_row_ok(seeds((1.0, 1.0), (3.0, 1.0)), seeds((1.0, 1.0), (3.42, 1.0)))


def test_count_row_refuses_unpaired_seeds():
    from pixer_cv.eval.budget_rule import count_row_ok

    with pytest.raises(ValueError, match="seed by seed: 2 bare vs 1 runs"):
        count_row_ok(seeds((1, 1), (1, 1)), seeds((1, 1)))
    with pytest.raises(ValueError, match="seed by seed"):
        count_row_ok([], [])
