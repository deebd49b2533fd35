"""Monocular VO on a KITTI-style sequence with and without PIXER.

    python examples/vo_kitti.py [SEQ_DIR]      # default: the bundled 35-frame KITTI 00 sample

SEQ_DIR may be this project's layout, a KITTI odometry ``sequences/NN`` folder, a TUM RGB-D
or an EuRoC sequence (see ``pixer_cv.data.sequences``).
"""
from __future__ import annotations

import sys

from pixer_cv import features
from pixer_cv.data.sequences import load_sequence
from pixer_cv.eval.vo import run_vo


def main(path: str = "sample") -> None:
    seq = load_sequence(path)
    print(f"{seq.name}: {len(seq)} frames, K =\n{seq.K}")
    variants = {"ORB": features.create("ORB", nfeatures=2000)}
    try:  # PIXER-wrapped detector, when the model package is available
        import pixer_cv

        variants["ORB+PIXER"] = pixer_cv.wrap(
            features.create("ORB", nfeatures=2000), model=pixer_cv.Pixer.from_pretrained()
        )
    except (ImportError, AttributeError, ValueError, FileNotFoundError) as exc:
        print(f"(PIXER not available: {exc})")
    for name, detector in variants.items():
        r = run_vo(seq, detector, seed=0)
        print(
            f"{name:10s} ATE {r.ate_rmse_m:.3f} m  RPE {r.rpe_rot_deg:.3f} deg / "
            f"{r.rpe_trans_dir_deg:.2f} deg  KP {r.kp_mean:.0f}  {r.frame_ms_median:.1f} ms/frame"
        )


if __name__ == "__main__":
    main(*sys.argv[1:2])
