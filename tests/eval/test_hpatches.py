"""hpatches: the layout reader and its refusals, the metrics on hand-computed cases (corner
order, H direction, pixel-centre rule, thresholds at their ties), and one sequence end to end
with a detector whose keypoints are known (hand-placed dots)."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from pixer_cv.eval.hpatches import (
    HPatchesConfig,
    check_matchers,
    corner_error,
    correct_counts,
    coverage,
    estimate_homography,
    evaluate_sequence,
    image_corners,
    inside,
    pair_metrics,
    parse_prefixes,
    read_homography,
    read_root,
    read_sequence,
    repeatability,
    warp,
)


def _T(tx, ty):
    return np.array([[1.0, 0, tx], [0, 1, ty], [0, 0, 1]])


PROJECTIVE = np.array([[0.95, 0.05, 4.0], [-0.03, 1.02, 2.0], [2e-4, -1e-4, 1.0]])


def write_sequence(folder, images, homographies, suffix=".ppm"):
    """``images`` {k: (H, W) uint8}, ``homographies`` {k: (3, 3)} in the official layout."""
    folder.mkdir(parents=True, exist_ok=True)
    for k, img in images.items():
        cv2.imwrite(str(folder / f"{k}{suffix}"), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    for k, H in homographies.items():
        np.savetxt(folder / f"H_1_{k}", H)
    return folder


def _flat(n=3, size=16):
    hs = {k: _T(k, 0) for k in range(2, n + 2)}
    return {k: np.full((size, size), 100, np.uint8) for k in range(1, n + 2)}, hs


# --- definitions ---------------------------------------------------------------------------

def test_warp_direction_and_pixel_centres_agree_with_warpPerspective():
    """H_1_k maps image-1 pixel coordinates (integer centres) to image k: a blob peaking at
    (x=10, y=20) of image 1, warped by cv2.warpPerspective with H = 2·I, peaks at (20, 40) —
    one pixel, not a tie (with half-pixel centres the peak would fall between two pixels)."""
    H = np.diag([2.0, 2.0, 1.0])
    ys, xs = np.mgrid[0:64, 0:64]
    img1 = np.exp(-((xs - 10.0) ** 2 + (ys - 20.0) ** 2) / 8.0).astype(np.float32)
    imgk = cv2.warpPerspective(img1, H, (64, 64), flags=cv2.INTER_LINEAR)
    assert np.argwhere(imgk == imgk.max()).tolist() == [[40, 20]]  # (row, col)
    assert warp(H, [[10, 20]]).tolist() == [[20.0, 40.0]]
    assert warp(_T(7, -5), [[0, 0], [1, 2]]).tolist() == [[7.0, -5.0], [8.0, -3.0]]
    H_proj = np.array([[1.0, 0, 0], [0, 1, 0], [0.5, 0, 1]])  # homogeneous division: w = 0.5x + 1
    assert warp(H_proj, [[2, 4]]).tolist() == [[1.0, 2.0]]


def test_inside_is_the_pixel_centre_rule():
    pts = [[-0.5, 0], [-0.51, 0], [5.49, 3.49], [5.5, 0], [0, 3.5], [0, -0.5]]
    assert inside(pts, (4, 6)).tolist() == [True, False, True, False, False, True]


def test_corner_order_and_corner_error_by_hand():
    assert image_corners((3, 5)).tolist() == [[0, 0], [4, 0], [4, 2], [0, 2]]
    # a scale 2 estimate against the identity: corner errors 0, 4, √20, 2 (corners at w−1, h−1)
    assert corner_error(np.diag([2.0, 2, 1]), np.eye(3), (3, 5)) == pytest.approx((6 + math.sqrt(20)) / 4, abs=1e-12)
    # an estimate off by a known translation of the truth (even projective): exactly its length
    assert corner_error(_T(3, 4) @ PROJECTIVE, PROJECTIVE, (40, 60)) == pytest.approx(5.0, abs=1e-9)
    assert corner_error(_T(3, 4), np.eye(3), (40, 60)) == 5.0
    assert corner_error(None, np.eye(3), (40, 60)) == math.inf


def test_correct_counts_ties_count_as_correct():
    p1 = np.zeros((4, 2))
    pk = np.array([[1.0, 0], [0, 3], [6, 8], [10.5, 0]])  # distances 1, 3, 10, 10.5
    assert correct_counts(np.eye(3), p1, pk).tolist() == [1, 1, 2, 2, 2, 2, 2, 2, 2, 3]
    assert correct_counts(_T(-1, 0), np.array([[1.0, 0]]), np.array([[0.0, 0]])).tolist() == [1] * 10
    assert correct_counts(np.eye(3), np.zeros((0, 2)), np.zeros((0, 2))).tolist() == [0] * 10


def test_repeatability_on_hand_placed_keypoints():
    """H = shift x by +2 in 10×10 images. Image 1's (8, 5) warps to (10, 5), outside; image
    k's (0.5, 0) warps back to (−1.5, 0), outside. Overlap: 3 + 3. Nearest distances: A→B
    0.5, 3, 1.118; B→A 0.5, 3, 3 — at ε = 3 (ties count) all 6 repeat, at ε = 2.9 three."""
    H = _T(2, 0)
    p1 = np.array([[0.0, 0], [5, 5], [8, 5], [1, 1]])
    pk = np.array([[2.0, 0.5], [7, 8], [0.5, 0], [3, 4]])
    assert repeatability(p1, pk, H, (10, 10), (10, 10), 3.0) == (1.0, 6, 6)
    assert repeatability(p1, pk, H, (10, 10), (10, 10), 2.9) == (0.5, 3, 6)
    assert repeatability(p1, np.array([[0.5, 0]]), H, (10, 10), (10, 10), 3.0) == (0.0, 0, 3)
    assert repeatability(np.zeros((0, 2)), np.zeros((0, 2)), H, (10, 10), (10, 10)) == (0.0, 0, 0)


def test_estimate_homography_exact_and_too_few():
    rng = np.random.default_rng(0)
    p1 = rng.uniform(0, 60, (20, 2))
    H = estimate_homography(p1, warp(PROJECTIVE, p1))
    assert corner_error(H, PROJECTIVE, (60, 60)) < 1e-4  # OpenCV refines in single precision
    assert estimate_homography(p1[:3], warp(PROJECTIVE, p1[:3])) is None


def _descriptors(n):
    """(n, 32) uint8 rows that differ pairwise in at least 32 bits (row i: byte i set to 255)."""
    d = np.zeros((n, 32), np.uint8)
    d[np.arange(n), np.arange(n)] = 255
    return d


def test_pair_metrics_both_matchers_by_hand():
    """8 keypoints, image k = H_1_k of image 1 except one 50 px off (and off image k's 50
    rows): both matchers match all 8 (identical descriptors), 7 are correct at every
    threshold, RANSAC drops the outlier; overlap 8 + 7, of which 7 + 7 repeat."""
    p1 = np.array([[5.0, 5], [50, 6], [52, 44], [7, 40], [30, 20], [20, 33], [41, 27], [12, 18]])
    pk = warp(PROJECTIVE, p1)
    pk[4] += [30, 40]
    des = _descriptors(8)
    res = pair_metrics((p1, des), (pk, des), PROJECTIVE, (50, 60), (50, 60), cv2.NORM_HAMMING,
                       HPatchesConfig(eps=3.0))
    assert res["keypoints"] == [8, 8] and res["overlap"] == 15
    assert res["repeatability"] == pytest.approx(14 / 15, abs=1e-15)
    for name in ("mnn", "ratio"):
        m = res["matchers"][name]
        assert m["matches"] == 8 and m["correct"] == [7] * 10
        assert m["corner_error"] < 1e-4
    res = pair_metrics((p1[:3], des[:3]), (pk[:3], des[:3]), PROJECTIVE, (50, 60), (50, 60),
                       cv2.NORM_HAMMING, HPatchesConfig(matchers=("mnn",)))
    assert list(res["matchers"]) == ["mnn"] and res["matchers"]["mnn"]["corner_error"] is None


def test_config_and_matcher_refusals():
    assert check_matchers(["MNN", " ratio"]) == ("mnn", "ratio")
    with pytest.raises(ValueError, match="unknown matcher 'knn'"):
        check_matchers(["mnn", "knn"])
    with pytest.raises(ValueError, match="max_pairs"):
        HPatchesConfig(max_pairs=-1)
    with pytest.raises(ValueError, match="eps"):
        HPatchesConfig(eps=0)


# --- layout --------------------------------------------------------------------------------

def test_read_sequence_and_root(tmp_path):
    imgs, hs = _flat(3)
    write_sequence(tmp_path / "v_a", imgs, hs)
    write_sequence(tmp_path / "i_b", imgs, hs, suffix=".png")
    (tmp_path / "notes").mkdir()  # not a sequence: ignored
    seqs = read_root(tmp_path)
    assert [s.name for s in seqs] == ["i_b", "v_a"] and [s.kind for s in seqs] == ["illumination", "viewpoint"]
    s = seqs[1]
    assert s.targets() == [2, 3, 4] and s.targets(2) == [2, 3]
    assert np.allclose(s.homographies[3], _T(3, 0)) and s.image(4).shape == (16, 16)
    assert [x.name for x in read_root(tmp_path, parse_prefixes("v_"))] == ["v_a"]
    assert [x.name for x in read_root(tmp_path, parse_prefixes(" i_b ,v_a"))] == ["i_b", "v_a"]
    assert coverage(("v_", "i_"), seqs) == {"kinds_found": ["viewpoint", "illumination"], "kinds_absent": [],
                                            "prefixes_absent": []}


def test_read_root_runs_on_the_kinds_present(tmp_path):
    """A root of viewpoint sequences only, under the default prefixes v_, i_: it is read (not
    refused), and coverage() names the kind found, the requested kind absent and the prefix that
    matched nothing; a prefix matching nothing beside one that matches is reported, not refused."""
    imgs, hs = _flat(2)
    for name in ("v_a", "v_b"):
        write_sequence(tmp_path / name, imgs, hs)
    seqs = read_root(tmp_path, parse_prefixes("v_,i_"))
    assert [s.name for s in seqs] == ["v_a", "v_b"]
    assert coverage(("v_", "i_"), seqs) == {"kinds_found": ["viewpoint"], "kinds_absent": ["illumination"],
                                            "prefixes_absent": ["i_"]}
    assert [s.name for s in read_root(tmp_path)] == ["v_a", "v_b"]  # the default prefixes
    seqs = read_root(tmp_path, parse_prefixes("v_b,v_zzz"))
    assert [s.name for s in seqs] == ["v_b"]
    assert coverage(("v_b", "v_zzz"), seqs) == {"kinds_found": ["viewpoint"], "kinds_absent": [],
                                                "prefixes_absent": ["v_zzz"]}
    # none of the requested prefixes: one line, with the prefixes the root does have
    with pytest.raises(ValueError, match=r"no sequence starts with 'i_'; the root has v_ \(2\) \(see --sequences\)$"):
        read_root(tmp_path, parse_prefixes("i_"))
    write_sequence(tmp_path / "i_c", imgs, hs)
    with pytest.raises(ValueError, match=r"no sequence starts with 'v_zzz' or 'i_q'; the root has v_ \(2\), i_ \(1\) "):
        read_root(tmp_path, parse_prefixes("v_zzz,i_q"))


def test_layout_refusals(tmp_path):
    with pytest.raises(FileNotFoundError, match="HPatches root not found"):
        read_root(tmp_path / "nope")
    with pytest.raises(ValueError, match=r"no HPatches sequence folder \(v_\* or i_\*\)"):
        read_root(tmp_path)
    imgs, hs = _flat(3)
    seq = write_sequence(tmp_path / "v_a", imgs, hs)
    with pytest.raises(ValueError, match="no sequence starts with 'i_'; the root has v_ "):
        read_root(tmp_path, ("i_",))
    with pytest.raises(ValueError, match="unknown sequence prefix 'x_'"):
        parse_prefixes("v_,x_")
    with pytest.raises(ValueError, match="at least one prefix"):
        parse_prefixes(" , ")
    (seq / "H_1_3").unlink()
    with pytest.raises(ValueError, match=r"v_a: missing H_1_3$"):
        read_sequence(seq)
    np.savetxt(seq / "H_1_3", _T(1, 1))
    (seq / "2.ppm").unlink()
    with pytest.raises(ValueError, match=r"v_a: missing image 2 \(2.ppm or 2.png\)$"):
        read_sequence(seq)
    (seq / "1.ppm").unlink()
    with pytest.raises(ValueError, match=r"missing image 1 \(1.ppm or 1.png\), image 2"):
        read_sequence(seq)
    lone = write_sequence(tmp_path / "v_lone", {1: imgs[1]}, {})
    with pytest.raises(ValueError, match="missing a second image and its H_1_k"):
        read_sequence(lone)
    bad = write_sequence(tmp_path / "v_bad", imgs, hs)
    (bad / "H_1_2").write_text("1 0 0\n0 1 0\n")
    with pytest.raises(ValueError, match="H_1_2: not an invertible 3x3 matrix"):
        read_sequence(bad)
    (bad / "H_1_2").write_text("1 0 0\n0 1 0\n0 0 x\n")
    with pytest.raises(ValueError, match="not an invertible 3x3 matrix"):
        read_homography(bad / "H_1_2")
    np.savetxt(bad / "H_1_2", np.zeros((3, 3)))
    with pytest.raises(ValueError, match="not an invertible 3x3 matrix"):
        read_sequence(bad)
    np.savetxt(bad / "H_1_2", np.eye(3))
    (bad / "3.ppm").write_bytes(b"not an image")
    with pytest.raises(ValueError, match=r"3.ppm: cannot be read as an image"):
        read_sequence(bad).image(3)
    with pytest.raises(ValueError, match="starts with v_ or i_"):
        read_sequence(write_sequence(tmp_path / "x_c", imgs, hs))
    with pytest.raises(FileNotFoundError, match="sequence folder not found"):
        read_sequence(tmp_path / "v_missing")


# --- one sequence, end to end, with known keypoints ------------------------------------------

DOTS = [(6, 5), (40, 9), (55, 50), (12, 44), (30, 28), (50, 30)]  # (x, y), not collinear


class DotDetector:
    """Keypoints at the non-zero pixels (response = value), descriptor row i = the value
    repeated (distinct values → distinct binary rows): a detector whose output is known."""

    def detect(self, image, mask=None):
        return self.detectAndCompute(image, mask)[0]

    def detectAndCompute(self, image, mask=None, descriptors=None, useProvidedKeypoints=False):
        ys, xs = np.nonzero(image)
        kps = [cv2.KeyPoint(float(x), float(y), 7.0, -1, float(image[y, x])) for x, y in zip(xs, ys)]
        des = np.repeat(image[ys, xs][:, None], 32, axis=1).astype(np.uint8)
        return kps, des

    def compute(self, image, keypoints, descriptors=None):
        return keypoints, np.stack([np.full(32, image[int(k.pt[1]), int(k.pt[0])], np.uint8) for k in keypoints])

    def defaultNorm(self):
        return cv2.NORM_HAMMING


def _dots(shift=(0, 0), size=64):
    img = np.zeros((size, size), np.uint8)
    for v, (x, y) in enumerate(DOTS, start=1):
        xx, yy = x + shift[0], y + shift[1]
        if 0 <= xx < size and 0 <= yy < size:
            img[yy, xx] = (v * 37) % 256  # 37, 74, 111, 148, 185, 222
    return img


def test_evaluate_sequence_on_known_keypoints(tmp_path, random_pixer):
    """Pair 1→2: a true shift of (+10, +3): dot (55, 50) leaves image 2 → 5 matches, all
    exact: MMA 1 at every threshold, corner error 0, repeatability 10/10. Pair 1→3: the
    dots shifted by (+5, +3) but H_1_3 says (+5, +7): every match 4 px off (MMA 0 below 4 px, 1
    from 4 px), corner error exactly 4, repeatability 0 at ε = 3."""
    from pixer_cv.eval.pose_quality import Choice
    from pixer_cv.policies import resolve_policy

    seq = write_sequence(tmp_path / "v_dots", {1: _dots(), 2: _dots((10, 3)), 3: _dots((5, 3))},
                         {2: _T(10, 3), 3: _T(5, 7)}, suffix=".png")
    choices = [Choice("pixer", resolve_policy(policy="auto", model=random_pixer), random_pixer)]
    res = evaluate_sequence(read_sequence(seq), DotDetector(), choices, HPatchesConfig())
    assert res["kind"] == "viewpoint" and res["targets"] == [2, 3]
    assert res["selections"] == ["bare", "pixer", "random", "response", "spread", "ssc", "quadtree"]
    for name in res["selections"]:  # a detector with no over-detection lever: every selection keeps all
        p2, p3 = res["per_pair"][name]
        assert p2["keypoints"] == [6, 5] and p3["keypoints"] == [6, 6]
        assert (p2["repeatability"], p2["overlap"]) == (1.0, 10)
        assert (p3["repeatability"], p3["overlap"]) == (0.0, 12)
        for m in ("mnn", "ratio"):
            assert p2["matchers"][m]["matches"] == 5 and p2["matchers"][m]["correct"] == [5] * 10
            assert p2["matchers"][m]["corner_error"] == pytest.approx(0.0, abs=1e-4)
            assert p3["matchers"][m]["matches"] == 6 and p3["matchers"][m]["correct"] == [0, 0, 0] + [6] * 7
            assert p3["matchers"][m]["corner_error"] == pytest.approx(4.0, abs=1e-4)
    # the corner-error AUC of the two pairs, errors [0, 4] (LightGlue's curve):
    #   t = 1 and 3: (0, 0), (0, 1/2), (t, 1/2): t·(1/2 + 1/2)/2 / t = 1/2
    #   t = 5: (0, 0), (0, 1/2), (4, 1), (5, 1): 4·(3/2)/2 + 1·2/2 = 4, /5 = 4/5
    from pixer_cv.eval.hpatches_stats import summarise

    for name in res["selections"]:
        auc = summarise([{**res, "detector": "DOT"}], "mnn", name)["homography_auc"]
        assert auc == pytest.approx({"1": 1 / 2, "3": 1 / 2, "5": 4 / 5}, abs=1e-4)  # corner error 0 to 1e-4
    res = evaluate_sequence(read_sequence(seq), DotDetector(), choices, HPatchesConfig(max_pairs=1))
    assert res["targets"] == [2]
    res = evaluate_sequence(read_sequence(seq), DotDetector(), choices, HPatchesConfig(eps=4.0))
    assert res["per_pair"]["spread"][1]["repeatability"] == 1.0  # 4 px off: repeated at ε = 4 (a tie)


# --- images 1 and k of different sizes (issue #47 item 2) ------------------------------------

def test_repeatability_with_images_of_different_sizes_by_hand():
    """Image 1 is 20 rows × 40 columns, image k 10 × 12; H = shift x by −2.

    Image-1 keypoints warp to (1, 1) and (10, 4) — inside image k —, (18, 5) (x ≥ 11.5) and
    (3, 15) (y ≥ 9.5) — inside a 20 × 40 image but not image k — and (−1, 3) (outside both).
    Image-k keypoints warp back to (3.5, 1), (13, 9) (x ≥ 11.5: outside a 10 × 12 image, inside
    image 1) and (11, 5.5), all three inside image 1. Overlap 2 + 3 = 5. Distances in image k:
    (1, 1)–(1.5, 1) 0.5 both ways; (10, 4)–(9, 5.5) √3.25 ≈ 1.80 both ways; (11, 9) is 5.10
    from (10, 4), its nearest: not repeated at ε = 3 → 4 of 5.

    The wrong sizes give other numbers: both sets checked against image 1's size → 4 of 7;
    the sizes swapped → 4 of 6; both against image k's → 4 of 4."""
    H = _T(-2, 0)
    p1 = np.array([[3.0, 1], [12, 4], [20, 5], [5, 15], [1, 3]])
    pk = np.array([[1.5, 1], [11, 9], [9, 5.5]])
    assert repeatability(p1, pk, H, (20, 40), (10, 12), 3.0) == (0.8, 4, 5)
    # the same keypoints with the roles of the images exchanged (H⁻¹, sizes swapped): the
    # symmetric score is the same 4 of 5
    assert repeatability(pk, p1, np.linalg.inv(H), (10, 12), (20, 40), 3.0) == (0.8, 4, 5)
    # at ε = 5.2 (11, 9) repeats too (5.10 from (10, 4)) → 5 of 5; (18, 5) and (3, 15) never count
    assert repeatability(p1, pk, H, (20, 40), (10, 12), 5.2) == (1.0, 5, 5)


def test_evaluate_sequence_with_a_smaller_image_k(tmp_path, random_pixer):
    """Image 1: the six dots in 64 × 64. Image 2: its crop rows 2–33, columns 4–51 (32 × 48),
    so H_1_2 = shift (−4, −2). Four dots stay in image 2: (6, 5) → (2, 3), (40, 9) → (36, 7),
    (30, 28) → (26, 26), (50, 30) → (46, 28); (55, 50) → (51, 48) and (12, 44) → (8, 42) leave
    it (rows ≥ 31.5) although they lie inside a 64 × 64 image. Overlap 4 + 4, all repeated at
    distance 0 → 1.0 (an image-1-sized check of the warped image-1 dots would give 8 of 10).
    Matches: mnn the 4 exact ones. ratio also matches dot 4 (value 148 = 0b10010100, gone
    from image 2) to dot 6 (222 = 0b11011110): Hamming 3·32 = 96 < 0.8 × 128 (its second
    nearest, 37 or 185, 4 bits a byte) — 5 matches, 4 correct at every threshold; dot 3 (111:
    3 bits from both 37 and 74) fails the ratio. RANSAC drops the wrong one: corner error 0."""
    from pixer_cv.eval.pose_quality import Choice
    from pixer_cv.policies import resolve_policy

    img1 = _dots()
    img2 = np.ascontiguousarray(img1[2:34, 4:52])
    assert img2.shape == (32, 48) and np.count_nonzero(img2) == 4
    seq = write_sequence(tmp_path / "v_crop", {1: img1, 2: img2}, {2: _T(-4, -2)}, suffix=".png")
    choices = [Choice("pixer", resolve_policy(policy="auto", model=random_pixer), random_pixer)]
    res = evaluate_sequence(read_sequence(seq), DotDetector(), choices, HPatchesConfig())
    for name in res["selections"]:
        (p2,) = res["per_pair"][name]
        assert p2["keypoints"] == [6, 4]
        assert (p2["repeatability"], p2["overlap"]) == (1.0, 8)
        for m, matches in (("mnn", 4), ("ratio", 5)):
            assert p2["matchers"][m]["matches"] == matches and p2["matchers"][m]["correct"] == [4] * 10
            assert p2["matchers"][m]["corner_error"] == pytest.approx(0.0, abs=1e-4)
