from __future__ import annotations

import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest

from pixer_cv.data import sequences as S
from pixer_cv.data.sequences import associate_nearest, detect_format, load_sequence, sample_path


def _poses(n):
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, 2, 3] = np.arange(n) * 0.5
    T[:, 0, 3] = np.sin(np.arange(n))
    return T


def _img(path: Path, value: int, shape=(24, 32), color=False):
    path.parent.mkdir(parents=True, exist_ok=True)
    img = np.full(shape, value, np.uint8)
    if color:
        img = np.dstack([img] * 3)
    assert cv2.imwrite(str(path), img)


def _kitti_lines(T):
    return "\n".join(" ".join(f"{v:.9e}" for v in P[:3].ravel()) for P in T) + "\n"


def make_pixer(root: Path, n=5, ext=".png") -> Path:
    for i in range(n):
        _img(root / "images" / f"{i:06d}{ext}", 10 * i)
    (root / "poses.txt").write_text(_kitti_lines(_poses(n)))
    (root / "calib.txt").write_text("700.0 710.0 16.0 12.0\n")
    (root / "timestamps.txt").write_text("\n".join(f"{0.1 * i:.6f}" for i in range(n)) + "\n")
    return root


def make_kitti(root: Path, seq="03", n=4) -> Path:
    sd = root / "sequences" / seq
    for i in range(n):
        _img(sd / "image_0" / f"{i:06d}.png", 20 * i)
    p0 = "7.188560e+02 0 6.071928e+02 0 0 7.188560e+02 1.852157e+02 0 0 0 1 0"
    (sd / "calib.txt").write_text(f"P0: {p0}\nP1: {p0}\n")
    (sd / "times.txt").write_text("\n".join(f"{0.1 * i:e}" for i in range(n)) + "\n")
    (root / "poses").mkdir(parents=True, exist_ok=True)
    (root / "poses" / f"{seq}.txt").write_text(_kitti_lines(_poses(n)))
    return root


def make_tum(root: Path, calib=True, name=None) -> Path:
    root = root / name if name else root
    stamps = [1.00, 1.033, 1.066, 1.10, 1.5]  # the last one has no ground truth nearby
    lines = ["# color images", "# file: 'x.bag'", "# timestamp filename"]
    for i, t in enumerate(stamps):
        _img(root / "rgb" / f"{t:.6f}.png", 30 * i, color=True)
        lines.append(f"{t:.6f} rgb/{t:.6f}.png")
    (root / "rgb.txt").write_text("\n".join(lines) + "\n")
    gt = ["# ground truth trajectory", "# timestamp tx ty tz qx qy qz qw"]
    for j in range(12):
        t = 0.995 + 0.01 * j
        # rotation of 90 deg about z at every stamp, position = (t, 0, 0)
        s = np.sqrt(0.5)
        gt.append(f"{t:.4f} {t:.4f} 0 0 0 0 {s:.6f} {s:.6f}")
    (root / "groundtruth.txt").write_text("\n".join(gt) + "\n")
    if calib:
        (root / "calib.txt").write_text("525.0 525.0 319.5 239.5\n")
    return root


SENSOR_YAML = """\
# General sensor definitions.
sensor_type: camera
comment: VI-Sensor cam0 (MT9M034)

# Sensor extrinsics wrt. the body-frame.
T_BS:
  cols: 4
  rows: 4
  data: [0.0, -1.0, 0.0, 0.1,
         1.0, 0.0, 0.0, 0.2,
         0.0, 0.0, 1.0, 0.3,
         0.0, 0.0, 0.0, 1.0]

# Camera specific definitions.
rate_hz: 20
resolution: [752, 480]
camera_model: pinhole
intrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv
distortion_model: radial-tangential
distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
"""


def make_euroc(root: Path, n=4) -> Path:
    cam = root / "mav0" / "cam0"
    lines = ["#timestamp [ns],filename"]
    for i in range(n):
        ns = 1403636579763555584 + i * 50_000_000
        _img(cam / "data" / f"{ns}.png", 40 * i)
        lines.append(f"{ns},{ns}.png")
    (cam / "data.csv").write_text("\n".join(lines) + "\n")
    (cam / "sensor.yaml").write_text(SENSOR_YAML)
    gtd = root / "mav0" / "state_groundtruth_estimate0"
    gtd.mkdir(parents=True)
    header = (
        "#timestamp,"
        " p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
        "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x, "
        "b_w_RS_S_y, b_w_RS_S_z, b_a_RS_S_x, b_a_RS_S_y, b_a_RS_S_z"
    )
    rows = [header]
    for j in range(4 * n * 10):
        ns = 1403636579763555584 - 20_000_000 + j * 5_000_000
        rows.append(f"{ns},{j * 0.01},1.0,2.0,1.0,0.0,0.0,0.0" + ",0" * 9)
    (gtd / "data.csv").write_text("\n".join(rows) + "\n")
    return root


# ----------------------------------------------------------------------------------- loaders
def test_pixer_layout(tmp_path):
    root = make_pixer(tmp_path / "seq", ext=".jpg")
    assert detect_format(root) == "pixer"
    seq = load_sequence(root)
    assert len(seq) == 5 and seq.source_format == "pixer"
    np.testing.assert_allclose(seq.K, [[700, 0, 16], [0, 710, 12], [0, 0, 1]])
    np.testing.assert_allclose(seq.poses, _poses(5), atol=1e-8)
    assert seq.poses.dtype == np.float64 and seq.K.dtype == np.float64
    np.testing.assert_allclose(seq.timestamps, np.arange(5) * 0.1)
    img = seq.image(2)
    assert img.dtype == np.uint8 and img.shape == (24, 32) and abs(int(img[0, 0]) - 20) <= 2
    assert len(load_sequence(root, max_frames=3)) == 3
    np.testing.assert_allclose(seq.centres, _poses(5)[:, :3, 3])


def test_pixer_layout_without_timestamps(tmp_path):
    root = make_pixer(tmp_path / "seq")
    (root / "timestamps.txt").unlink()
    np.testing.assert_allclose(load_sequence(root).timestamps, np.arange(5))


@pytest.mark.parametrize("via", ["root", "seqdir"])
def test_kitti_native(tmp_path, via):
    root = make_kitti(tmp_path / "kitti")
    seq = load_sequence(root, sequence="3") if via == "root" else load_sequence(root / "sequences" / "03")
    assert seq.source_format == "kitti" and seq.name == "kitti_03" and len(seq) == 4
    np.testing.assert_allclose(seq.K, [[718.856, 0, 607.1928], [0, 718.856, 185.2157], [0, 0, 1]])
    np.testing.assert_allclose(seq.poses, _poses(4), atol=1e-8)
    np.testing.assert_allclose(seq.timestamps, np.arange(4) * 0.1)


def test_kitti_root_needs_sequence_when_several(tmp_path):
    root = make_kitti(tmp_path / "kitti", "00")
    make_kitti(root, "01")
    with pytest.raises(ValueError, match="sequence"):
        load_sequence(root)
    with pytest.raises(FileNotFoundError, match="07"):
        load_sequence(root, sequence="07")
    (root / "poses" / "01.txt").unlink()
    with pytest.raises(FileNotFoundError, match="01.txt"):
        load_sequence(root, sequence="01")


def test_tum(tmp_path):
    root = make_tum(tmp_path / "tum")
    seq = load_sequence(root)
    assert seq.source_format == "tum"
    assert len(seq) == 4 and seq.meta["dropped_unassociated"] == 1
    np.testing.assert_allclose(seq.K[0, 0], 525.0)
    # nearest ground truth for 1.033 is 1.035 (|dt| = 0.002)
    assert seq.poses[1, 0, 3] == pytest.approx(1.035)
    np.testing.assert_allclose(seq.poses[0, :3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-6)
    assert seq.image(0).ndim == 2


def test_tum_default_camera(tmp_path):
    root = make_tum(tmp_path, calib=False, name="some_sequence")
    with pytest.warns(UserWarning, match="fr1"):
        seq = load_sequence(root)
    assert seq.K[0, 0] == pytest.approx(517.3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_sequence(root, camera="fr3").K[0, 0] == pytest.approx(535.4)
    with pytest.raises(ValueError, match="fr1, fr2, fr3"):
        load_sequence(root, camera="fr9")
    named = make_tum(tmp_path, calib=False, name="rgbd_dataset_freiburg2_desk")
    with pytest.warns(UserWarning, match="fr2"):
        assert load_sequence(named).K[0, 0] == pytest.approx(520.9)


@pytest.mark.parametrize("sub", ["", "mav0"])
def test_euroc(tmp_path, sub):
    root = make_euroc(tmp_path / "MH_01")
    seq = load_sequence(root / sub if sub else root)
    assert seq.source_format == "euroc" and seq.name == "MH_01" and len(seq) == 4
    np.testing.assert_allclose(seq.K, [[458.654, 0, 367.215], [0, 457.296, 248.375], [0, 0, 1]])
    T_BS = np.array([[0, -1, 0, 0.1], [1, 0, 0, 0.2], [0, 0, 1, 0.3], [0, 0, 0, 1.0]])
    # image 1 at +50 ms; ground truth at -20 ms + 5 ms * j -> j = 14, x = 0.14
    T_WB = np.eye(4)
    T_WB[:3, 3] = [0.14, 1.0, 2.0]
    np.testing.assert_allclose(seq.poses[1], T_WB @ T_BS, atol=1e-9)
    np.testing.assert_allclose(np.diff(seq.timestamps), 0.05, atol=1e-6)


def test_sample_path_and_sample():
    p = sample_path()
    assert (p / "poses.txt").is_file() and (p / "ATTRIBUTION.md").is_file()
    seq = load_sequence("sample", max_frames=2)
    assert len(seq) == 2 and seq.image(0).shape == (376, 1241)
    assert sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) <= 10 * 1024 * 1024


def test_associate_nearest():
    idx = associate_nearest(np.array([0.0, 1.0, 2.04, 5.0]), np.array([2.0, 0.01, 1.015]), 0.02)
    assert idx.tolist() == [1, 2, -1, -1]
    assert associate_nearest(np.array([1.0]), np.array([]), 0.1).tolist() == [-1]


def test_registry_lists_formats():
    assert set(S.FORMATS.names()) == {"PIXER", "KITTI", "TUM", "EUROC"}


# ----------------------------------------------------------------------------------- errors
def test_missing_path_and_unknown_layout(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope"):
        load_sequence(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="not a recognised sequence layout"):
        load_sequence(tmp_path / "empty")


def test_wrong_pose_count(tmp_path):
    root = make_pixer(tmp_path / "seq")
    (root / "poses.txt").write_text(_kitti_lines(_poses(4)))
    with pytest.raises(ValueError, match=r"poses\.txt.*4 poses but 5 images"):
        load_sequence(root)


def test_bad_pose_line(tmp_path):
    root = make_pixer(tmp_path / "seq")
    (root / "poses.txt").write_text(_kitti_lines(_poses(5)) + "1 2 3\n")
    with pytest.raises(ValueError, match=r"poses\.txt:6: expected 12 numbers"):
        load_sequence(root)


@pytest.mark.parametrize("text", ["700 710 16\n", "a b c d\n", "", "-1 700 16 12\n"])
def test_bad_calib(tmp_path, text):
    root = make_pixer(tmp_path / "seq")
    (root / "calib.txt").write_text(text)
    with pytest.raises(ValueError, match=r"calib\.txt"):
        load_sequence(root)


def test_missing_calib_and_timestamps_mismatch(tmp_path):
    root = make_pixer(tmp_path / "seq")
    (root / "calib.txt").unlink()
    with pytest.raises(FileNotFoundError, match=r"calib\.txt"):
        load_sequence(root)
    root2 = make_pixer(tmp_path / "seq2")
    (root2 / "timestamps.txt").write_text("0\n1\n")
    with pytest.raises(ValueError, match=r"timestamps\.txt"):
        load_sequence(root2)


def test_missing_and_corrupt_image(tmp_path):
    root = make_pixer(tmp_path / "seq")
    seq = load_sequence(root)
    seq.image_paths[1].unlink()
    with pytest.raises(FileNotFoundError, match="000001"):
        seq.image(1)
    seq.image_paths[2].write_bytes(b"not an image")
    with pytest.raises(ValueError, match="000002"):
        seq.image(2)


def test_kitti_bad_calib(tmp_path):
    root = make_kitti(tmp_path / "kitti")
    (root / "sequences" / "03" / "calib.txt").write_text("P1: 1 2 3\n")
    with pytest.raises(ValueError, match="P0"):
        load_sequence(root)


def test_tum_errors(tmp_path):
    root = make_tum(tmp_path / "tum")
    (root / "groundtruth.txt").write_text("1.0 0 0 0 0 0 0\n")
    with pytest.raises(ValueError, match=r"groundtruth\.txt:1: expected 8"):
        load_sequence(root)
    (root / "groundtruth.txt").write_text("100.0 0 0 0 0 0 0 1\n")
    with pytest.raises(ValueError, match="within 0.02 s"):
        load_sequence(root)


def test_euroc_errors(tmp_path):
    root = make_euroc(tmp_path / "V1")
    yaml = root / "mav0" / "cam0" / "sensor.yaml"
    yaml.write_text(SENSOR_YAML.replace("intrinsics: [458.654, 457.296, 367.215, 248.375]", "x: 1"))
    with pytest.raises(ValueError, match="intrinsics"):
        load_sequence(root)
    (root / "mav0" / "state_groundtruth_estimate0" / "data.csv").unlink()
    yaml.write_text(SENSOR_YAML)
    with pytest.raises(FileNotFoundError, match="state_groundtruth_estimate0"):
        load_sequence(root)
