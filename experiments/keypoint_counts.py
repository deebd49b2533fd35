"""How ``wrap()`` changes keypoint counts: per detector on the bundled sample (35 KITTI frames),
the bare detector, ``wrap(det)`` (default policy and mode) and ``wrap(det, mode="mask")``.

    python experiments/keypoint_counts.py > results/keypoint_counts.md

Capped detectors (ORB ``nfeatures``, GFTT ``maxCorners``) refill their cap inside F in mask
mode only when F is an area mask; the default is a keypoint-level selection, whose F covers
the whole image, so both modes return the same keypoints (the table shows it).
"""
from __future__ import annotations

import sys

import numpy as np


def main() -> int:
    import pixer_cv
    from pixer_cv import features
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.policies import AUTO

    seq = load_sequence("sample")
    frames = [seq.image(i) for i in range(len(seq))]
    model = pixer_cv.Pixer.from_pretrained()
    rows = []
    for name, kwargs in (("ORB", {}), ("SIFT", {}), ("BRISK", {}), ("FAST", {}), ("GFTT", {}),
                         ("FAST_RAW", {"threshold": 25})):
        try:
            features.create(name, **kwargs)
        except ValueError as exc:  # e.g. BRISK on OpenCV 5
            print(f"<!-- {name}: {exc} -->")
            continue
        counts = {"bare": [], "filter": [], "mask": []}
        for img in frames:
            counts["bare"].append(len(features.create(name, **kwargs).detect(img, None)))
            for mode in ("filter", "mask"):
                det = pixer_cv.wrap(features.create(name, **kwargs), model=model, mode=mode)
                counts[mode].append(len(det.detect(img, None)))
        b, f, m = (float(np.mean(counts[k])) for k in ("bare", "filter", "mask"))
        label = name if not kwargs else f"{name} ({', '.join(f'{k}={v}' for k, v in kwargs.items())})"
        rows.append((label, b, f, 100 * (f / b - 1), m, 100 * (m / b - 1)))
    print(f"Keypoints per frame, mean over the {len(frames)} frames of the bundled sample; default "
          f"policy `{AUTO}` (pixer_cv {pixer_cv.__version__}). Command: "
          "`python experiments/keypoint_counts.py`.\n")
    print("| detector (pixer_cv.create) | bare | wrap(det) | change | wrap(det, mode=\"mask\") | change |")
    print("|---|---|---|---|---|---|")
    for label, b, f, df, m, dm in rows:
        print(f"| {label} | {b:.0f} | {f:.0f} | {df:+.1f} % | {m:.0f} | {dm:+.1f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
