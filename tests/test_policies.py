"""Threshold policies: counts kept, budgets honoured, spreading measurable."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import pixer_cv
from pixer_cv.policies import AreaKeep, Fixed, Spread, apply_policy, parse_policy


@pytest.mark.parametrize("keep", [0.3, 0.5, 0.9])
def test_area_keep_ratio_keeps_that_fraction(keep, kitti_frame, random_pixer):
    f = apply_policy(AreaKeep(keep), random_pixer.featureness(kitti_frame))
    assert abs(f.keep_fraction - keep) < 0.02
    assert f.uncertainty[f.mask > 0].max() <= f.uncertainty[f.mask == 0].min() + 1e-6
    g = apply_policy(AreaKeep(keep, by="score"), random_pixer.featureness(kitti_frame))
    s = g.prob * (1 - g.uncertainty)
    assert abs(g.keep_fraction - keep) < 0.02 and s[g.mask > 0].min() >= s[g.mask == 0].max() - 1e-6


@pytest.mark.parametrize("keep", [0.25, 0.5])
def test_keypoint_keep_ratio_counts(keep, kitti_frame, ramp_pixer):
    bare = cv2.ORB_create(1000).detect(kitti_frame)
    w = pixer_cv.wrap(cv2.ORB_create(1000), model=ramp_pixer, policy=Spread(keep=keep, pool=1, veto=1 - keep))
    kps, desc = w.detectAndCompute(kitti_frame, None)
    assert len(kps) == round(keep * len(bare)) and len(desc) == len(kps)
    # the kept ones have the highest S = P·(1−U) = x/W·(1 − y/H)
    s = lambda k: (k.pt[0] / 1240) * (1 - k.pt[1] / 375)  # noqa: E731
    assert min(map(s, kps)) >= np.quantile([s(k) for k in bare], 1 - keep) - 0.01


def test_budget_is_honoured_and_spreads(kitti_frame, ramp_pixer):
    w = pixer_cv.wrap(cv2.ORB_create(3000), model=ramp_pixer, policy=Spread(n=300, pool=1, cell=64))
    kps = w.detect(kitti_frame)
    assert len(kps) == 300
    plain = pixer_cv.wrap(cv2.ORB_create(3000), model=ramp_pixer, policy=Spread(n=300, pool=1, veto=0.9))
    top = plain.detect(kitti_frame)
    occupied = lambda ks: len({(int(k.pt[0] // 64), int(k.pt[1] // 64)) for k in ks})  # noqa: E731
    assert abs(len(top) - 300) <= 1
    assert occupied(kps) > 1.5 * occupied(top)   # grid round-robin covers more of the image
    few = pixer_cv.wrap(cv2.ORB_create(100), model=ramp_pixer, policy=Spread(n=500, pool=1))
    assert len(few.detect(kitti_frame)) == len(cv2.ORB_create(100).detect(kitti_frame))


def test_policy_validation_and_parsing():
    with pytest.raises(ValueError):
        AreaKeep(0.0)
    with pytest.raises(ValueError):
        Spread(rank="magic")
    with pytest.raises(ValueError):
        Spread(n=-1)
    with pytest.raises(ValueError):
        Spread(pool=0.5)
    with pytest.raises(ValueError):
        Fixed(sigma_t=2)
    assert parse_policy("spread:500") == Spread(n=500)
    assert parse_policy("area-keep:0.7") == AreaKeep(0.7)
    assert parse_policy("fixed:0,0.2") == Fixed(0.0, 0.2)
    with pytest.raises(ValueError, match="unknown policy"):
        parse_policy("magic:1")
    with pytest.raises(TypeError, match="policy"):
        pixer_cv.wrap(cv2.ORB_create(), model=pixer_cv.Pixer(), policy=5)


def test_wrap_default_is_the_auto_policy(kitti_frame, random_pixer):
    import cv2

    import pixer_cv
    from pixer_cv.policies import AUTO, PIXER, Fixed, auto, parse_policy, pixer

    w = pixer_cv.wrap(cv2.ORB_create(2000))
    assert w.policy == auto() == parse_policy("auto") == parse_policy(AUTO)
    assert AUTO == "spread:keep=1,pool=1.5,rank=response"  # the rule's choice (issue #46): the 32-px spread
    assert not w.policy.needs_maps() and w._pixer is None  # the default loads no network
    # a model (or weights=) turns PIXER on: its learned choice
    wm = pixer_cv.wrap(cv2.ORB_create(2000), model=random_pixer)
    assert wm.policy == pixer() == parse_policy("pixer") == parse_policy(PIXER) == auto(random_pixer)
    assert PIXER == "spread:keep=1,pool=1.5" and wm.policy.needs_maps()
    assert pixer_cv.wrap(cv2.ORB_create(2000), policy="pixer").policy == parse_policy(PIXER)
    assert not isinstance(w.policy, Fixed)
    n_bare = len(cv2.ORB_create(2000).detect(kitti_frame))
    kept = len(w.detect(kitti_frame))
    assert kept == n_bare  # the count the client configured (over-detected, then chosen)
    # thresholds select the paper's rule; a policy text is parsed; both at once is an error
    assert pixer_cv.wrap(cv2.ORB_create(), model=random_pixer, sigma_t=0.2).policy == Fixed(0.0, 0.2)
    assert pixer_cv.wrap(cv2.ORB_create(), model=random_pixer, policy="spread:300").policy == parse_policy("spread:300")
    with pytest.raises(ValueError, match="not both"):
        pixer_cv.wrap(cv2.ORB_create(), model=random_pixer, sigma_t=0.2, policy="spread:300")
    with pytest.raises(ValueError, match="number expected"):
        parse_policy("spread:keep=lots")


def test_spread_keep_and_spread_control_spread_out(kitti_frame, ramp_pixer):
    """spread keeps round(k·N), ranked by S but over more grid cells than plain top-k;
    the spread control does the same by response at equal count."""
    from pixer_cv.eval.controls import apply_control
    from pixer_cv.policies import spread_select

    bare = cv2.ORB_create(1500).detect(kitti_frame)
    top = pixer_cv.wrap(cv2.ORB_create(1500), model=ramp_pixer, policy=Spread(keep=0.4, pool=1, veto=0.6)).detect(kitti_frame)
    spread = pixer_cv.wrap(cv2.ORB_create(1500), model=ramp_pixer, policy=Spread(keep=0.4, pool=1)).detect(kitti_frame)
    cells = lambda kps: len({(int(k.pt[0] // 32), int(k.pt[1] // 32)) for k in kps})  # noqa: E731
    assert len(spread) == len(top) == round(0.4 * len(bare))
    assert cells(spread) > 1.3 * cells(top)
    assert parse_policy("spread:0.4,pool=1") == Spread(keep=0.4, pool=1)
    kept, _ = apply_control(list(bare), None, ("spread", 0.4), np.random.default_rng(0))
    best, _ = apply_control(list(bare), None, ("response", 0.4), np.random.default_rng(0))
    assert len(kept) == len(best) and cells(kept) > cells(best)
    # spread_select: the best point of every cell comes before any cell's second best
    pts = np.array([[1.0, 1.0], [2.0, 2.0], [40.0, 1.0]])
    assert list(spread_select(pts, np.array([3.0, 2.0, 1.0]), 2)) == [0, 2]


def test_retired_policy_texts_are_refused():
    """The policies retired from the package (docs/results.md, retired experiments) no longer
    parse; each but ``cell-veto`` has an equivalent ``spread:`` text."""
    for text in ("veto:0.3", "keypoint-keep:0.5", "spread-keep:0.5", "budget:1000"):
        with pytest.raises(ValueError, match="unknown policy"):
            parse_policy(text)
    pts = np.array([[1, 1], [2, 2], [3, 3], [40, 40], [70, 5], [71, 6]], float)
    s, z = np.array([0.9, 0.1, 0.5, 0.2, 0.3, 0.8]), np.zeros(6)
    # what `veto:0.3` did: veto ⌈0.3·6⌉ = 2 lowest S (indices 1, 3)
    assert Spread(keep=0.7, pool=1, veto=0.3).select(pts, s, z, z, (100, 100)).tolist() == [0, 2, 4, 5]


def test_every_documented_policy_text_parses():
    """Every concrete policy text in the README and docs parses (placeholders such as `K`, `N`
    and the one text documented as invalid are skipped); bad ones raise naming the forms."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    pages = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    found = set()
    for page in pages:
        text = page.read_text(encoding="utf-8")
        found |= set(re.findall(r"`((?:spread|fixed|area-keep)(?::[^`\s]*)?)`", text))
        found |= set(re.findall(r'policy="((?:spread|fixed|area-keep|auto)[^"]*)"', text))
    concrete = {t for t in found if not re.search(r"[A-Z]|\.\.\.|\||:$|:X", t)} - {"spread:1000.7"}
    assert {"spread:keep=1,pool=1.5", "area-keep:0.5,score", "spread:0.5,pool=1"} <= concrete
    for text in sorted(concrete):
        assert isinstance(parse_policy(text), (Spread, Fixed, AreaKeep)), text
    for bad in ("spread:1000.7", "spread:n=1000.7", "spread:keep=1.5", "spread:rank=random",
                "budget:1000", "spread:0.5,pool=1,rank=score,veto=0.2,cell=32,floor=0,extra"):
        with pytest.raises(ValueError, match="accepted: auto, pixer, area-keep"):
            parse_policy(bad)


def test_parser_defects_of_issue_26():
    """The error names spread's real positional order; a repeated name=value is refused; a
    directly built policy checks its field types."""
    from pixer_cv.policies import AreaKeep, Spread, parse_policy

    with pytest.raises(ValueError, match=r"spread:keep\|n,pool,rank,veto,cell,floor"):
        parse_policy("spread:0.5,100")  # read as pool = 100: out of range
    with pytest.raises(ValueError, match="keep given twice"):
        parse_policy("spread:keep=1,keep=0.5")
    with pytest.raises(TypeError, match="n must be an integer"):
        Spread(n=2.5)
    with pytest.raises(TypeError, match="keep must be a number"):
        AreaKeep(keep="0.5")
    with pytest.raises(TypeError):
        Spread(pool=True)
    assert parse_policy("spread:0.5,2").pool == 2.0


def test_detector_input_error_names_the_detector_not_the_image(camera):
    import cv2 as _cv2

    import pixer_cv
    from pixer_cv.wrapper import DetectorInputError

    w = pixer_cv.wrap(_cv2.ORB_create(100))
    with pytest.raises(DetectorInputError, match=r"ORB\.detect.* raised cv2\.error .*dtype float64"):
        w.detect(camera.astype(np.float64) / 255.0)


@pytest.mark.parametrize("policy", [None, "pixer"])
@pytest.mark.parametrize("concurrent", [True, False])
def test_one_input_check_on_every_path(camera, policy, concurrent):
    """issue #47: a float image in 0–255 gets the range message whatever the path (the default
    runs no network; PIXER concurrent or not); a uint16 image gets OpenCV's whole message, the
    cause and the fix."""
    import cv2 as _cv2

    import pixer_cv
    from pixer_cv.wrapper import DetectorInputError

    w = pixer_cv.wrap(_cv2.ORB_create(100), policy=policy, concurrent=concurrent)
    for method in (w.detect, lambda img: w.detectAndCompute(img, None)):
        with pytest.raises(ValueError, match=r"float image must be in \[0, 1\], got range \[0, 255\] \(divide by 255"):
            method(camera.astype(np.float32))
        with pytest.raises(ValueError, match="NaN or inf"):
            method(np.full((64, 64), np.nan, np.float32))
    with pytest.raises(DetectorInputError) as exc:
        w.detect(camera.astype(np.uint16) * 257)
    msg = str(exc.value)
    assert "dtype uint16" in msg and "(image // 257).astype(np.uint8)" in msg
    # OpenCV's whole message, its lines joined (the first names the function, the last the check)
    try:
        _cv2.ORB_create(100).detect(camera.astype(np.uint16) * 257)
    except _cv2.error as raw:
        lines = [ln.strip() for ln in str(raw).strip().splitlines() if ln.strip()]
    assert len(lines) > 1 and msg.endswith("OpenCV said: " + " ".join(lines))
    with pytest.raises(DetectorInputError, match=r"\(image \* 255\)\.round\(\)\.astype\(np\.uint8\)"):
        w.detect(camera.astype(np.float64) / 255.0)


def test_auto_follows_the_models_utility_head():
    """``auto`` = AUTO without a model; with a model the caller chose, ``pixer`` of it: PIXER
    without a utility head; with one, the card's policy (or AUTO_UTILITY). The texts "auto"
    and "pixer" given to resolve_policy mean the same with the model."""
    from types import SimpleNamespace

    from pixer_cv.policies import AUTO, AUTO_UTILITY, PIXER, WORDS, auto, parse_policy, pixer, resolve_policy

    plain = SimpleNamespace(has_utility=False, meta={})
    headed = SimpleNamespace(has_utility=True, meta={})
    carded = SimpleNamespace(has_utility=True, meta={"utility_head": {"policy": "spread:keep=1,pool=2,rank=response,veto=0.3,veto_by=utility"}})
    assert WORDS == ("auto", "pixer")
    assert auto() == parse_policy(AUTO) and auto(None) == parse_policy("auto")
    assert auto(plain) == pixer(plain) == pixer() == parse_policy(PIXER)
    assert auto(headed) == pixer(headed) == parse_policy(AUTO_UTILITY)
    assert pixer(headed).veto_by == "utility" and pixer(headed).veto == 0.2 and pixer(headed).rank == "response"
    assert pixer(carded).pool == 2.0 and pixer(carded).veto == 0.3 and auto(carded) == pixer(carded)
    assert resolve_policy(policy="auto", model=headed) == pixer(headed)
    assert resolve_policy(policy=" AUTO ") == parse_policy(AUTO)
    assert resolve_policy(policy=" AUTO ", model=plain) == parse_policy(PIXER)
    assert resolve_policy(policy="Pixer") == parse_policy(PIXER)
    assert resolve_policy(policy="pixer", model=carded) == pixer(carded)
    assert resolve_policy(policy="spread:0.5", model=headed) == parse_policy("spread:0.5")
    assert resolve_policy() == parse_policy("fixed:0,0.1")  # no default given: the paper's rule


def test_only_the_utility_veto_widens():
    from pixer_cv.policies import AUTO, AUTO_UTILITY, parse_policy

    assert not parse_policy(AUTO).widens()
    assert parse_policy(AUTO_UTILITY).widens()
    assert not parse_policy("spread:keep=1,pool=1.5,rank=response,veto=0.2").widens()
    assert not parse_policy("fixed:0,0.1").widens()


def test_a_half_given_threshold_pair():
    """issue #47: p_t alone is refused (σ_t = 0.10 would silently keep ~0 keypoints); σ_t alone
    takes the paper's p_t = 0."""
    from pixer_cv.policies import Fixed, resolve_policy

    with pytest.raises(ValueError, match=r"p_t=0.2 was given without sigma_t: give both .*sigma_t=1 keeps by P alone"):
        resolve_policy(p_t=0.2)
    with pytest.raises(ValueError, match="p_t must be in"):
        resolve_policy(p_t=1.5)  # a bad value is named first
    assert resolve_policy(sigma_t=0.3) == Fixed(0.0, 0.3)
    assert resolve_policy(p_t=0.2, sigma_t=1.0) == Fixed(0.2, 1.0)
    with pytest.raises(ValueError, match="without sigma_t"):
        pixer_cv.wrap(cv2.ORB_create(), p_t=0.2)
