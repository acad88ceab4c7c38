"""The SLAM front end's image operations against OpenCV (opencv-python-headless) as the
oracle: CLAHE and the bilateral filter within 1 grey level on 99 % of pixels, Canny edge maps
overlapping at least 95 % (intersection over union), pyramidal KLT within 0.05 px of the true
synthetic shift and of OpenCV's track."""
import cv2
import numpy as np
import pytest
from PIL import Image

from conftest import isotherm

W, H = 320, 256


def smooth_field(rng, sigma):
    noise = rng.normal(size=(H, W)).astype(np.float32)
    return cv2.GaussianBlur(noise, (0, 0), sigma)


def thermal_like(seed):
    """Low-contrast warm blobs and rectangles on a smooth background, with sensor noise: the
    content a preprocessed thermal frame has."""
    rng = np.random.default_rng(seed)
    img = 90 + 400 * smooth_field(rng, 12)
    yy, xx = np.mgrid[0:H, 0:W]
    for _ in range(6):
        cx, cy, r = rng.uniform(20, W - 20), rng.uniform(20, H - 20), rng.uniform(8, 40)
        img += rng.uniform(30, 90) * ((xx - cx) ** 2 + (yy - cy) ** 2 < r * r)
    for _ in range(4):
        x0, y0 = rng.integers(0, W - 60), rng.integers(0, H - 60)
        img[y0 : y0 + rng.integers(15, 60), x0 : x0 + rng.integers(15, 60)] -= rng.uniform(20, 60)
    img += rng.normal(scale=2.0, size=img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def save(path, img):
    Image.fromarray(img).save(path)
    return path


def load(path):
    return np.asarray(Image.open(path))


IMAGES = [0, 1, 2]


@pytest.mark.parametrize("seed", IMAGES)
@pytest.mark.parametrize("clip,tiles", [(2.0, 8), (4.0, 4), (40.0, 8)])
def test_clahe_matches_opencv(tmp_path, seed, clip, tiles):
    img = thermal_like(seed)
    ours = tmp_path / "ours.png"
    isotherm("image", "clahe", save(tmp_path / "in.png", img), ours, "--clip-limit", clip, "--tiles", tiles)
    ref = cv2.createCLAHE(clipLimit=clip, tileGridSize=(tiles, tiles)).apply(img)
    diff = np.abs(load(ours).astype(int) - ref.astype(int))
    assert np.mean(diff <= 1) >= 0.99 and diff.max() <= 2, (np.mean(diff <= 1), diff.max())
    assert np.mean(diff == 0) > 0.95


@pytest.mark.parametrize("seed", IMAGES)
@pytest.mark.parametrize("d,sc,ss", [(5, 75.0, 75.0), (9, 20.0, 3.0), (0, 30.0, 2.0)])
def test_bilateral_matches_opencv(tmp_path, seed, d, sc, ss):
    img = thermal_like(seed)
    ours = tmp_path / "ours.png"
    isotherm("image", "bilateral", save(tmp_path / "in.png", img), ours, "--diameter", d, "--sigma-color", sc, "--sigma-space", ss)
    ref = cv2.bilateralFilter(img, d, sc, ss)
    diff = np.abs(load(ours).astype(int) - ref.astype(int))
    assert np.mean(diff <= 1) >= 0.99 and diff.max() <= 2, (np.mean(diff <= 1), diff.max())


@pytest.mark.parametrize("seed", IMAGES)
@pytest.mark.parametrize("low,high", [(50, 150), (20, 60), (100, 200)])
def test_canny_matches_opencv(tmp_path, seed, low, high):
    img = cv2.GaussianBlur(thermal_like(seed), (3, 3), 0)
    ours = tmp_path / "ours.png"
    isotherm("image", "canny", save(tmp_path / "in.png", img), ours, "--low", low, "--high", high)
    ref = cv2.Canny(img, low, high, apertureSize=3, L2gradient=False) > 0
    mine = load(ours) > 0
    assert ref.sum() > 500, "the test image must have edges"
    iou = (mine & ref).sum() / (mine | ref).sum()
    assert iou >= 0.95, iou


def shifted_texture(shift):
    """A band-limited texture evaluated exactly at x − shift (no resampling error)."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    x, y = xx - shift[0], yy - shift[1]
    rng = np.random.default_rng(5)
    img = np.full((H, W), 128.0)
    for _ in range(12):
        kx, ky = rng.uniform(-0.25, 0.25, size=2)
        img += rng.uniform(5, 15) * np.sin(kx * x + ky * y + rng.uniform(0, 6.28))
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("shift", [(0.37, -0.21), (2.6, 1.4), (-7.3, 5.8)])
def test_klt_matches_the_true_shift_and_opencv(tmp_path, shift):
    a, b = shifted_texture((0.0, 0.0)), shifted_texture(shift)
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(40, W - 40, 200), rng.uniform(40, H - 40, 200)]).astype(np.float32)
    np.savetxt(tmp_path / "pts.txt", pts)
    isotherm("image", "klt", save(tmp_path / "a.png", a), save(tmp_path / "b.png", b), "--points", tmp_path / "pts.txt", "--out", tmp_path / "t.txt")
    ours = np.loadtxt(tmp_path / "t.txt")
    ref, status, _ = cv2.calcOpticalFlowPyrLK(a, b, pts.reshape(-1, 1, 2), None, winSize=(21, 21), maxLevel=3,
                                              criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01))
    ok = (ours[:, 2] == 1) & (status[:, 0] == 1)
    assert ok.mean() > 0.95
    truth = pts + np.array(shift, dtype=np.float32)
    err_truth = np.linalg.norm(ours[ok, :2] - truth[ok], axis=1)
    err_cv = np.linalg.norm(ours[ok, :2] - ref[ok, 0, :], axis=1)
    cv_truth = np.linalg.norm(ref[ok, 0, :] - truth[ok], axis=1)
    assert np.median(err_truth) < 0.05 and np.percentile(err_truth, 95) < 0.05, (np.median(err_truth), np.percentile(err_truth, 95), np.median(cv_truth))
    assert np.percentile(err_cv, 95) < 0.05, np.percentile(err_cv, 95)
