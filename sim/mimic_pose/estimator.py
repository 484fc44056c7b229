"""Multi-person mediapipe pose on a stream of RGB frames (the Tasks PoseLandmarker in VIDEO mode:
the detector runs while fewer than `max_people` people are tracked, landmarks are tracked between
frames).

Output per person: 33 rows of [u_px, v_px, visibility, presence, x_m, y_m, z_m], where (u, v) are
image pixels and (x, y, z) mediapipe's metric world landmarks: hip-centred, with the camera's
axes (x right, y down, z away from the camera), so only a translation places them in the camera.
"""

import contextlib
import os

import numpy as np

from .bundle import ensure_bundle


@contextlib.contextmanager
def quiet_native_stderr():
    """mediapipe's C++ side writes start-up chatter (no GPU, XNNPACK, feedback tensors) straight
    to fd 2; it is silenced while mediapipe runs. Python exceptions still carry every error."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)

LANDMARKS = 33
COLUMNS = 7


class PoseEstimator:
    def __init__(self, model_dir, max_people, min_detection_confidence, min_presence_confidence, min_tracking_confidence, crop_detection_confidence):
        with quiet_native_stderr():
            self._create(model_dir, max_people, min_detection_confidence, min_presence_confidence, min_tracking_confidence, crop_detection_confidence)

    def _create(self, model_dir, max_people, min_detection_confidence, min_presence_confidence, min_tracking_confidence, crop_detection_confidence):
        import mediapipe as mp
        from mediapipe.tasks.python import BaseOptions, vision

        self._mp = mp
        bundle = ensure_bundle(model_dir)

        def landmarker(mode, detection_confidence, **extra):
            options = vision.PoseLandmarkerOptions(
                base_options=BaseOptions(model_asset_path=bundle),
                running_mode=mode,
                num_poses=int(max_people),
                min_pose_detection_confidence=float(detection_confidence),
                min_pose_presence_confidence=float(min_presence_confidence),
                **extra,
            )
            return vision.PoseLandmarker.create_from_options(options)

        self._landmarker = landmarker(vision.RunningMode.VIDEO, min_detection_confidence, min_tracking_confidence=float(min_tracking_confidence))
        # a second, IMAGE-mode landmarker for crops of the frame (people the tracked full-frame
        # pass lost or never found: its detector misses small and backlit people)
        self._crop_landmarker = landmarker(vision.RunningMode.IMAGE, crop_detection_confidence)
        self._last_ms = -1

    def detect(self, rgb, width, height, time_s):
        """People in one frame: (count, flat list of count × 33 × 7 floats)."""
        frame = np.frombuffer(rgb, dtype=np.uint8).reshape(int(height), int(width), 3)
        # VIDEO mode needs strictly increasing integer milliseconds
        ms = max(int(round(float(time_s) * 1000.0)), self._last_ms + 1)
        self._last_ms = ms
        image = self._mp.Image(image_format=self._mp.ImageFormat.SRGB, data=frame)
        with quiet_native_stderr():
            result = self._landmarker.detect_for_video(image, ms)
        people = len(result.pose_landmarks)
        out = np.empty((people, LANDMARKS, COLUMNS), dtype=np.float64)
        for i, (image_lms, world_lms) in enumerate(zip(result.pose_landmarks, result.pose_world_landmarks)):
            for j, (a, b) in enumerate(zip(image_lms, world_lms)):
                out[i, j] = (a.x * width, a.y * height, a.visibility or 0.0, a.presence or 0.0, b.x, b.y, b.z)
        return people, out.ravel().tolist()

    def detect_regions(self, rgb, width, height, regions):
        """People in crops [(x0, y0, x1, y1) px] of one frame, in frame pixels: (count, flat list as `detect`)."""
        frame = np.frombuffer(rgb, dtype=np.uint8).reshape(int(height), int(width), 3)
        rows = []
        for x0, y0, x1, y1 in regions:
            crop = np.ascontiguousarray(frame[int(y0):int(y1), int(x0):int(x1)])
            if crop.shape[0] < 16 or crop.shape[1] < 16:
                continue
            cw, ch = crop.shape[1], crop.shape[0]
            with quiet_native_stderr():
                result = self._crop_landmarker.detect(self._mp.Image(image_format=self._mp.ImageFormat.SRGB, data=crop))
            for image_lms, world_lms in zip(result.pose_landmarks, result.pose_world_landmarks):
                rows.append([(x0 + a.x * cw, y0 + a.y * ch, a.visibility or 0.0, a.presence or 0.0, b.x, b.y, b.z) for a, b in zip(image_lms, world_lms)])
        return len(rows), np.asarray(rows, dtype=np.float64).ravel().tolist()

    def close(self):
        self._landmarker.close()
        self._crop_landmarker.close()
