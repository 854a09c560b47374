"""Face stage: detection, landmarks, alignment, masks, on the bundled photos.

Thresholds were measured on this machine (numbers in the comments) and set with a margin; each one
would fail for a wrong axis, a swapped eye, a missing half-pixel or a broken mapping back from the crop.
"""


import cv2
import numpy as np
import pytest

from basrelief.config import PipelineConfig
from basrelief.core.errors import ConfigError, FaceNotFoundError
from basrelief.face import (CHIN, FOREHEAD, LEFT_EYE, MOUTH_LEFT, MOUTH_RIGHT, NOSE_TIP, RIGHT_EYE, align_face,
                            canonical_landmarks, canonical_mesh, dense_maps, detect_faces, eye_centres, eye_regions,
                            face_mask, find_landmarks, invert_affine, piecewise_affine_warp, rasterise_triangles,
                            similarity_from_landmarks, soft_face_mask, transform_points, warp_image)
from basrelief.face.align import fit_similarity
from basrelief.core.imageio import read_image
from conftest import PHOTOS

SIZE = (701, 841)
FACE = "face"  # the paper's region, the face filling the frame


def _photo(name):
    return read_image(PHOTOS / name, colour=True)


@pytest.fixture(scope="module")
def astronaut():
    return _photo("astronaut.png")


@pytest.fixture(scope="module")
def lm(astronaut):
    return find_landmarks(astronaut)


# ------------------------------------------------------------------------------------ detection

def test_one_face_in_the_astronaut_photo_where_it_is(astronaut):
    dets = detect_faces(astronaut)
    assert len(dets) == 1
    d = dets[0]
    # Looked at: the face spans about x 180-300, y 60-230; measured box (177, 80, 272, 175), score 0.92.
    assert d.score > 0.8
    x0, y0, x1, y1 = d.box
    assert 160 < x0 < 200 and 250 < x1 < 300 and 60 < y0 < 110 and 150 < y1 < 200
    right_eye, left_eye, nose, mouth = d.keypoints[:4]
    assert right_eye[0] < nose[0] < left_eye[0]  # subject's right eye is on the image's left
    assert max(right_eye[1], left_eye[1]) < nose[1] < mouth[1]


def test_uint8_and_grey_inputs_give_the_same_face(astronaut):
    d = detect_faces(astronaut)[0]
    d8 = detect_faces((astronaut * 255 + 0.5).astype(np.uint8))[0]
    dg = detect_faces(astronaut @ np.array([0.299, 0.587, 0.114], np.float32))[0]
    assert np.abs(d8.box - d.box).max() < 2.0
    assert np.abs(dg.box - d.box).max() < 10.0  # measured 5.7 px: grey is a different input, same face


def test_blank_image_has_no_face_and_raises():
    assert detect_faces(np.zeros((200, 300, 3), np.float32)) == []
    with pytest.raises(FaceNotFoundError, match="no face found in blank.png"):
        find_landmarks(np.full((240, 320, 3), 0.5, np.float32), source="blank.png")


def test_the_cat_is_not_a_human_face():
    # Measured: the best BlazeFace anchor on the cat scores 0.495 (just under 0.5), and the landmark
    # model's face score on that box is 0.004, so both layers refuse it.
    with pytest.raises(FaceNotFoundError, match="chelsea.png"):
        find_landmarks(_photo("chelsea.png"), source="chelsea.png")


def test_small_face_found_through_tiles(astronaut):
    # At 0.35 scale the face box is ~33 px of 512: missed on the whole frame, found in a tile.
    small = cv2.resize(astronaut, None, fx=0.35, fy=0.35)
    canvas = np.zeros((512, 512, 3), np.float32)
    canvas[100:100 + small.shape[0], 50:50 + small.shape[1]] = small
    dets = detect_faces(canvas)
    assert len(dets) == 1
    expected = np.array([177, 80, 272, 175]) * 0.35 + [50, 100, 50, 100]
    assert np.abs(dets[0].box - expected).max() < 8  # measured 5 px


def test_a_face_cropped_tighter_than_the_detector_expects_is_found_with_a_margin(astronaut, lm):
    """The astronaut cropped to 0.7 of her landmarks' extent, enlarged 3x: the face fills the picture, the detector
    misses it on the picture itself, and the landmarks found with a margin round it land where hers are."""
    p = lm.points[:, :2]
    (cx, cy), (w, h) = p.mean(axis=0), 0.7 * np.ptp(p, axis=0)
    r0, c0 = int(cy - h / 2), int(cx - w / 2)
    crop = np.ascontiguousarray(astronaut[r0:int(cy + h / 2), c0:int(cx + w / 2)])
    assert not detect_faces(crop)  # measured: no detection on the crop as it is
    big = cv2.resize(crop, None, fx=3, fy=3, interpolation=cv2.INTER_CUBIC)
    found = find_landmarks(big)
    back = found.points[:, :2] / 3 + [c0, r0]  # the crop's landmarks in the photo's pixels
    eyes = np.hypot(*(p[list(LEFT_EYE)].mean(axis=0) - p[list(RIGHT_EYE)].mean(axis=0)))
    assert np.median(np.hypot(*(back - p).T)) < 0.1 * eyes  # measured ~0.04 eye distances
    assert 0 <= found.points[NOSE_TIP, 0] < big.shape[1] and 0 <= found.points[NOSE_TIP, 1] < big.shape[0]


def test_a_face_filling_the_photo_keeps_its_proportions(astronaut, lm):
    """The astronaut cropped to 0.8 of her landmarks' extent: the landmark model's crop runs off the photo, and
    the photo's edge carried on there (not a black band) keeps her face's width: 0.969 of hers on the whole photo
    (measured; 0.894 with the black band, which spread or shrank the points with the light on Extended Yale B)."""
    p = lm.points[:, :2]
    (cx, cy), (w, h) = p.mean(axis=0), 0.8 * np.ptp(p, axis=0)
    r0, c0 = int(cy - h / 2), int(cx - w / 2)
    crop = np.ascontiguousarray(astronaut[r0:int(cy + h / 2), c0:int(cx + w / 2)])
    q = find_landmarks(crop).points[:, :2] + [c0, r0]
    width = np.linalg.norm(q[234] - q[454]) / np.linalg.norm(p[234] - p[454])  # cheek to cheek at the ears
    assert abs(width - 1.0) < 0.06


def test_two_faces_largest_first_and_chosen_by_index(astronaut):
    face = astronaut[20:270, 100:350]
    small = cv2.resize(face, None, fx=0.7, fy=0.7)
    canvas = np.zeros((250, 250 + small.shape[1], 3), np.float32)
    canvas[:, :250] = face
    y0 = (250 - small.shape[0]) // 2
    canvas[y0:y0 + small.shape[0], 250:] = small
    dets = detect_faces(canvas)
    assert len(dets) == 2 and dets[0].size > dets[1].size
    assert dets[0].centre[0] < 250 < dets[1].centre[0]
    assert find_landmarks(canvas).points[NOSE_TIP, 0] < 250
    second = find_landmarks(canvas, 1)
    # the small copy's nose: (222.6 - 100) * 0.7 + 250 = 335.8, (130.5 - 20) * 0.7 + y0
    assert abs(second.points[NOSE_TIP, 0] - 335.8) < 4 and abs(second.points[NOSE_TIP, 1] - (77.4 + y0)) < 4
    with pytest.raises(ConfigError, match="face 2 asked for, but the photo has 2 face"):
        find_landmarks(canvas, 2)


# ------------------------------------------------------------------------------------ landmarks

def test_landmarks_in_plausible_places(lm):
    p = lm.points
    assert p.shape == (468, 3) and p.dtype == np.float32
    assert lm.score > 0.9
    re, le = eye_centres(p)
    nose, mouth_y = p[NOSE_TIP], (p[MOUTH_LEFT, 1] + p[MOUTH_RIGHT, 1]) / 2
    assert re[0] < nose[0] < le[0]
    assert max(re[1], le[1]) < nose[1] < mouth_y < p[CHIN, 1]
    assert p[FOREHEAD, 1] < min(re[1], le[1])
    # Measured eye-centre distance 43.8 px, box side 94: the eyes are ~0.46 of the face box apart.
    eye_dist = np.linalg.norm(le - re)
    assert 0.35 < eye_dist / lm.detection.size < 0.6
    box = lm.detection.box
    inner = p[list(LEFT_EYE + RIGHT_EYE) + [NOSE_TIP, MOUTH_LEFT, MOUTH_RIGHT]]
    assert np.all((inner[:, 0] > box[0]) & (inner[:, 0] < box[2]) & (inner[:, 1] > box[1]) & (inner[:, 1] < box[3]))
    # z: larger = nearer the viewer; the nose tip is the nearest point of the face, the oval farther.
    assert p[NOSE_TIP, 2] > np.percentile(p[:, 2], 95)
    assert p[NOSE_TIP, 2] > p[CHIN, 2]


@pytest.mark.parametrize("angle", [15.0, -15.0])
def test_rotated_photo_roll_recovered_and_landmarks_follow(astronaut, lm, angle):
    m = cv2.getRotationMatrix2D((255.5, 255.5), angle, 1.0)  # OpenCV: positive = counter-clockwise
    turned = find_landmarks(cv2.warpAffine(astronaut, m, (512, 512)))
    # Measured: roll change 14.70 / -14.65 degrees, landmarks within median 0.4 px, max 1.1 px.
    assert abs((turned.roll_deg - lm.roll_deg) - angle) < 2.0
    err = np.linalg.norm(turned.points[:, :2] - transform_points(lm.points, m)[:, :2], axis=1)
    assert np.median(err) < 1.5 and err.max() < 4.0


# ------------------------------------------------------------------------------------ alignment

def test_canonical_layout():
    c = canonical_landmarks(SIZE, region=FACE)
    re, le = eye_centres(c)
    assert abs(re[1] - le[1]) < 1e-3 and abs((re[0] + le[0]) / 2 - 350) < 1e-3  # level and centred
    assert abs((c[CHIN, 1] - c[FOREHEAD, 1]) - 0.5 * 841) < 1e-3
    bust = canonical_landmarks(SIZE)  # the default region leaves room for hair and shoulders
    assert abs((bust[CHIN, 1] - bust[FOREHEAD, 1]) - 0.3 * 841) < 1e-3 and bust[CHIN, 1] < 0.6 * 841
    assert c[:, 0].min() > 0 and c[:, 0].max() < 700 and c[:, 1].min() > 0 and c[:, 1].max() < 840


def test_fit_similarity_recovers_a_known_similarity():
    rng = np.random.default_rng(0)
    src = rng.uniform(0, 500, (5, 2))
    t = np.radians(23.0)
    a = 1.7 * np.array([[np.cos(t), -np.sin(t), 10.0 / 1.7], [np.sin(t), np.cos(t), -40.0 / 1.7]])
    np.testing.assert_allclose(fit_similarity(src, transform_points(src, a)), a, atol=1e-9)


def test_alignment_round_trip_and_landing(astronaut, lm):
    a = similarity_from_landmarks(lm.points, SIZE)
    aligned = transform_points(lm.points, a)
    back = transform_points(aligned, invert_affine(a))
    assert np.abs(back[:, :2] - lm.points[:, :2]).max() < 0.5
    canon = canonical_landmarks(SIZE)
    # The three alignment points: measured 2.7, 2.6, 3.2 px from their targets (three points, four
    # parameters); the whole face: median 11 px (her proportions are not the canonical model's).
    from basrelief.face.align import _anchor_points

    assert np.linalg.norm(_anchor_points(aligned) - _anchor_points(canon), axis=1).max() < 6
    assert np.median(np.linalg.norm(aligned[:, :2] - canon[:, :2], axis=1)) < 25
    re, le = eye_centres(aligned)
    # roll removed: measured 0.57 degrees left (the nose tip, slightly off the eyes' midline, pulls)
    assert abs(np.degrees(np.arctan2(le[1] - re[1], le[0] - re[0]))) < 1.0
    # Image round trip: photo -> frame -> photo on the face region, mean abs error measured 0.010.
    img = warp_image(astronaut, a, SIZE)
    assert img.shape == (841, 701, 3) and img.dtype == np.float32
    again = warp_image(img, invert_affine(a), (512, 512))
    assert np.abs(again - astronaut)[80:170, 180:270].mean() < 0.03


def test_rasterised_triangles_cover_the_canonical_face_exactly_once():
    v, tri = canonical_mesh()
    c = canonical_landmarks(SIZE)
    index = rasterise_triangles(c, tri, SIZE)
    inside = index >= 0
    # Coverage equals the filled face oval (the mesh's only boundary), up to its 1-px outline.
    from basrelief.face.landmarks import FACE_OVAL

    oval = np.zeros((841, 701), np.uint8)
    cv2.fillPoly(oval, [np.round(c[list(FACE_OVAL), :2]).astype(np.int32)], 1)
    diff = np.logical_xor(inside, oval.astype(bool)).sum()
    assert diff < 0.01 * oval.sum()
    # each covered pixel's centre is inside its own triangle (barycentrics >= 0)
    rows, cols = np.nonzero(inside)
    t = tri[index[rows, cols]]
    d = c[:, :2].astype(np.float64)[t]
    e1, e2 = d[:, 1] - d[:, 0], d[:, 2] - d[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    dx, dy = cols - d[:, 0, 0], rows - d[:, 0, 1]
    b1 = (dx * e2[:, 1] - dy * e2[:, 0]) / det
    b2 = (dy * e1[:, 0] - dx * e1[:, 1]) / det
    assert b1.min() > -1e-6 and b2.min() > -1e-6 and (b1 + b2).max() < 1 + 1e-6


def test_dense_warp_is_exact_on_an_affine_and_puts_landmarks_on_canonical(astronaut, lm):
    _, tri = canonical_mesh()
    canon = canonical_landmarks(SIZE, region=FACE)
    # Points related by one affine: the piecewise warp must equal that affine everywhere on the mesh,
    # and (with it as the outer map) off the mesh too.
    a = similarity_from_landmarks(lm.points, SIZE, region=FACE)
    mx, my, inside = dense_maps(transform_points(canon, invert_affine(a)), canon, tri, SIZE, outer_affine=a)
    inv = invert_affine(a)
    cols, rows = np.meshgrid(np.arange(701), np.arange(841))
    assert np.abs(mx - (inv[0, 0] * cols + inv[0, 1] * rows + inv[0, 2])).max() < 1e-2
    assert np.abs(my - (inv[1, 0] * cols + inv[1, 1] * rows + inv[1, 2])).max() < 1e-2
    # On the photo: each canonical landmark's pixel samples where that landmark is in the photo.
    mx, my, inside = dense_maps(lm.points, canon, tri, SIZE, outer_affine=a)
    r, c = np.round(canon[:, 1]).astype(int), np.round(canon[:, 0]).astype(int)
    ok = inside[r, c]
    err = np.hypot(mx[r, c] - lm.points[:, 0], my[r, c] - lm.points[:, 1])[ok]
    # rounding to the pixel moves the sample by <= 0.71 canonical px; measured max 0.36 photo px, 94% covered
    assert ok.mean() > 0.9 and err.max() < 0.6
    out = piecewise_affine_warp(astronaut, lm.points, canon, size=SIZE, outer_affine=a)
    assert out.shape == (841, 701, 3) and np.isfinite(out).all()
    sim = warp_image(astronaut, a, SIZE)
    # far from the face the dense warp is the similarity warp
    assert np.abs(out[:60] - sim[:60]).max() < 1e-4 and np.abs(out[-60:] - sim[-60:]).max() < 1e-4


def test_align_face_dense_and_similarity(astronaut, lm):
    img, a, pts = align_face(astronaut, lm.points)
    np.testing.assert_allclose(pts[:, :2], transform_points(lm.points, a)[:, :2], atol=1e-4)
    img_d, a_d, pts_d = align_face(astronaut, lm.points, dense=True)
    np.testing.assert_allclose(a_d, a)
    np.testing.assert_allclose(pts_d, canonical_landmarks(SIZE))
    img_s, _, _ = align_face(astronaut, lm.points, (350, 420))
    assert img_s.shape == (420, 350, 3)


# ------------------------------------------------------------------------------------ masks

def test_face_mask_and_eye_regions(lm):
    a = similarity_from_landmarks(lm.points, SIZE, region=FACE)
    pts = transform_points(lm.points, a)
    m = face_mask(pts, SIZE)
    soft = soft_face_mask(pts, SIZE)
    eyes = eye_regions(pts, SIZE)
    assert m.dtype == bool and m.shape == (841, 701) and eyes.dtype == bool
    assert soft.dtype == np.float32 and soft.min() >= 0 and soft.max() <= 1
    r, c = np.round(pts[:, 1]).astype(int), np.round(pts[:, 0]).astype(int)
    assert m[r[NOSE_TIP], c[NOSE_TIP]] and m[r[CHIN] - 5, c[CHIN]]
    assert not m[5, 5] and not m[835, 695]
    # extended upward: covers some forehead above landmark 10 but not the top of the frame
    assert m[r[FOREHEAD] - 20, c[FOREHEAD]] and not m[20, c[FOREHEAD]]
    # the mask is one blob, about the face's area (measured 18.6% of the frame)
    n, _ = cv2.connectedComponents(m.astype(np.uint8))
    assert n == 2 and 0.1 < m.mean() < 0.35
    assert eyes[r[LEFT_EYE[0]], c[LEFT_EYE[0]]] and eyes[r[RIGHT_EYE[0]], c[RIGHT_EYE[0]]]
    assert not eyes[r[NOSE_TIP], c[NOSE_TIP]] and not eyes[r[MOUTH_LEFT], c[MOUTH_LEFT]]
    n, _ = cv2.connectedComponents(eyes.astype(np.uint8))
    assert n == 3  # two eyes, apart
    assert eyes.sum() < m.sum() and np.all(m[eyes])


def test_the_region_and_the_frame_size_are_validated():
    with pytest.raises(ConfigError, match="region"):
        PipelineConfig(region="torso")
    with pytest.raises(ConfigError, match="region"):
        canonical_landmarks(SIZE, region="torso")
    with pytest.raises(ConfigError, match="working frame's size"):
        PipelineConfig(size=(4, 4))


# ------------------------------------------------------------------------------------ harder detections

def _side_lit_ict(azimuth_deg, *, background, exposure=1.0):
    from support.groundtruth import render_photo
    from basrelief.heads.models import ict_face

    a = np.radians(azimuth_deg)
    tp = render_photo(ict_face(), light=(np.sin(a), 0.0, np.cos(a)), ambient=0.0, background=background)
    return tp.photo * np.float32(exposure)


def _near(det, box, tol):
    return np.abs(det.box - np.asarray(box, np.float32)).max() < tol


def test_full_range_anchors_follow_its_ssd_options():
    from basrelief.face.detect import FULL_RANGE, SHORT_RANGE, anchors

    a = anchors(FULL_RANGE)
    assert a.shape == (2304, 2) and len(anchors(SHORT_RANGE)) == 896
    assert np.allclose(a[0], [0.5 / 48, 0.5 / 48]) and np.allclose(a[1], [1.5 / 48, 0.5 / 48])  # row-major, x first


def test_face_lit_from_the_side_is_found():
    # Azimuth +25 deg, no ambient: the shadow side is dim but the short-range pass finds it (before and after).
    d = detect_faces(_side_lit_ict(25, background=0.8))
    assert len(d) == 1 and d[0].score > 0.8  # measured 0.94, box (138, 195, 390, 446)
    assert _near(d[0], (138, 195, 390, 446), 15)


def test_face_lit_at_90_degrees_on_black_is_found_by_the_full_range_pass():
    from basrelief.face.detect import MIN_DETECTION_SCORE, _candidates

    photo = _side_lit_ict(90, background=0.0)
    assert len(_candidates(photo, MIN_DETECTION_SCORE)[2]) == 0  # measured: the short-range model alone misses it
    d = detect_faces(photo)
    assert len(d) == 1 and 130 < d[0].centre[0] < 380 and 190 < d[0].centre[1] < 450


def test_dark_side_lit_face_is_found_on_the_equalised_copy():
    from basrelief.face.detect import FULL_RANGE, MIN_DETECTION_SCORE, _candidates

    photo = _side_lit_ict(60, background=0.0, exposure=0.05)  # 60 deg, no ambient, 1/20 exposure
    assert len(_candidates(photo, MIN_DETECTION_SCORE)[2]) == 0
    assert len(_candidates(photo, MIN_DETECTION_SCORE, model=FULL_RANGE)[2]) == 0  # both models miss the raw photo
    d = detect_faces(photo)
    assert len(d) == 1 and 130 < d[0].centre[0] < 380 and 190 < d[0].centre[1] < 450


@pytest.mark.slow
def test_small_face_in_a_large_canvas_is_found_by_the_tile_pyramid(astronaut):
    small = cv2.resize(astronaut, None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA)
    canvas = np.full((2000, 2000, 3), 0.5, np.float32)
    canvas[900:1028, 700:828] = small  # the face box is ~24 px of 2000 (1.2 %)
    dets = detect_faces(canvas)
    assert len(dets) == 1
    expected = np.array([177, 80, 272, 175]) * 0.25 + [700, 900, 700, 900]
    assert np.abs(dets[0].box - expected).max() < 8  # measured 4 px, score 0.92 (tiles of 250 px)
    assert find_landmarks(canvas).score > 0.5


def test_three_quarter_view_camera_man_is_found():
    from skimage.data import camera

    d = detect_faces(camera())  # found before and after the new passes: short-range, score 0.79
    assert len(d) == 1 and _near(d[0], (179, 121, 263, 205), 12)
    assert find_landmarks(camera()).score > 0.5


def test_grey_mean_is_numpys_channel_mean_bit_for_bit():
    from basrelief.face.detect import grey_mean

    rng = np.random.default_rng(3)
    img = (rng.random((61, 47, 3)) * 10.0 ** rng.integers(-8, 3, (61, 47, 3))).astype(np.float32)
    for a in (img, img[::2, ::3]):  # the contrast check reads a subsample
        np.testing.assert_array_equal(grey_mean(a), a.mean(axis=2))


def test_batched_landmark_crops_equal_single_runs(astronaut):
    # A pass's six crops go to the model as one batch: each gives what it gives alone, bit for bit.
    from basrelief.face.detect import run_model
    from basrelief.face.landmarks import CROP_SCALES, _as_rgb_float, _model_batch, _rect_affine

    det = detect_faces(astronaut)[0]
    side = 1.5 * float(det.box[2] - det.box[0])
    batch = _model_batch(_as_rgb_float(astronaut), [_rect_affine(det.centre, side * s, det.roll_deg) for s in CROP_SCALES])
    raw, flags = run_model("face_landmark.tflite", batch)
    for k in range(len(batch)):
        one_raw, one_flag = run_model("face_landmark.tflite", batch[k:k + 1])
        np.testing.assert_array_equal(raw[k:k + 1], one_raw)
        np.testing.assert_array_equal(flags[k:k + 1], one_flag)
