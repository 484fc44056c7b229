#!/usr/bin/env python3
"""Run SAM 3D Body on every frame of a video and write mimic's 3DB sequence file.

Runs where 3DB runs (a CUDA GPU with facebookresearch/sam-3d-body and its weights installed):

    python tools/sam3d_dump.py clip.mp4 clip.sam3d.npz --checkpoint model.ckpt --mhr mhr_model.pt [--every 1] [--vertices]

Output format: `mimic.sam3d_sequence` version 1 (docs/formats.md), one row per detected person
per frame ("long" layout), every per-person key of 3DB's output stacked along the first axis.
The writer needs only numpy; the estimator is any object with
`process_one_image(rgb_image) -> list[dict]` returning 3DB's per-person dicts.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

FORMAT_VERSION = 1
# per-person keys and shapes (FACTS §1); keys 3DB may omit are marked optional
PERSON_KEYS = {
    "bbox": ((4,), True), "focal_length": ((), False), "pred_cam_t": ((3,), True),
    "pred_keypoints_3d": ((70, 3), True), "pred_keypoints_2d": ((70, 2), True),
    "pred_joint_coords": ((127, 3), True), "pred_global_rots": ((127, 3, 3), True),
    "pred_vertices": ((18439, 3), False), "global_rot": ((3,), True),
    "body_pose_params": ((133,), True), "hand_pose_params": ((108,), True),
    "shape_params": ((45,), True), "scale_params": ((28,), True), "expr_params": ((72,), True),
    "mhr_model_params": ((204,), True), "pred_pose_raw": ((266,), False),
    "lhand_bbox": ((4,), False), "rhand_bbox": ((4,), False),
}


class SequenceWriter:
    """Collects per-frame 3DB outputs and writes one sequence file."""

    def __init__(self, fps: float, image_size: tuple[int, int], keep_vertices: bool = False):
        self.fps = float(fps)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.keep_vertices = keep_vertices
        self.rows: list[tuple[int, int, dict]] = []
        self.n_frames = 0

    def add_frame(self, frame_index: int, people: list[dict]) -> None:
        self.n_frames = max(self.n_frames, frame_index + 1)
        for person_index, person in enumerate(people):
            row = {}
            for key, value in person.items():
                if key == "pred_vertices" and not self.keep_vertices:
                    continue
                if key not in PERSON_KEYS:
                    continue  # e.g. masks: not part of the sequence format
                arr = np.asarray(value, dtype=np.float32)
                shape, _ = PERSON_KEYS[key]
                if arr.shape != shape and not (shape == () and arr.size == 1):
                    raise ValueError(f"frame {frame_index}, person {person_index}: key {key} has shape {arr.shape}, expected {shape}")
                row[key] = arr.reshape(shape)
            missing = [k for k, (_, req) in PERSON_KEYS.items() if req and k not in row]
            if missing:
                raise ValueError(f"frame {frame_index}, person {person_index}: missing keys {missing}")
            self.rows.append((frame_index, person_index, row))

    def write(self, path: str) -> None:
        n = len(self.rows)
        keys = sorted(set.intersection(*(set(r[2]) for r in self.rows))) if self.rows else []
        out = {
            "mimic_sam3d_sequence_version": np.array([FORMAT_VERSION], dtype=np.int64),
            "fps": np.array([self.fps], dtype=np.float64),
            "n_frames": np.array([self.n_frames], dtype=np.int64),
            "image_size": np.array(self.image_size, dtype=np.int64),
            "frame_index": np.array([r[0] for r in self.rows], dtype=np.int64).reshape(n),
            "time_s": np.array([r[0] / self.fps for r in self.rows], dtype=np.float64).reshape(n),
            "person_index": np.array([r[1] for r in self.rows], dtype=np.int64).reshape(n),
            "track_id": np.full(n, -1, dtype=np.int64),
        }
        for key in keys:
            out[key] = np.stack([r[2][key] for r in self.rows]).astype(np.float32)
        tmp = path + ".partial.npz"
        np.savez_compressed(tmp, **out)
        os.replace(tmp, path)


def run(video: str, out: str, estimator, every: int = 1, keep_vertices: bool = False) -> None:
    import cv2  # present wherever sam-3d-body runs

    cap = cv2.VideoCapture(video)
    if not cap.isOpened():
        sys.exit(f"{video}: cannot open the video")
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    writer = SequenceWriter(fps / every, (w, h), keep_vertices)
    index = 0
    kept = 0
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        if index % every == 0:
            people = estimator.process_one_image(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
            writer.add_frame(kept, list(people or []))
            kept += 1
        index += 1
    writer.n_frames = kept
    writer.write(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("video")
    ap.add_argument("out")
    ap.add_argument("--every", type=int, default=1, help="run 3DB on every Nth frame (default 1)")
    ap.add_argument("--vertices", action="store_true", help="keep the 18439 mesh vertices (large)")
    ap.add_argument("--checkpoint", required=True, help="SAM 3D Body's model.ckpt")
    ap.add_argument("--mhr", required=True, help="its assets/mhr_model.pt")
    args = ap.parse_args()
    # the same loader as mimic's sam3d backend (sim/mimic_pose/sam3d.py)
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "sim"))
    from mimic_pose.sam3d import MissingPiece, load_estimator

    try:
        estimator = load_estimator(args.checkpoint, args.mhr)
    except MissingPiece as e:
        sys.exit(f"sam3d_dump: needs {e.missing}; fix: {e.fix}")
    run(args.video, args.out, estimator, args.every, args.vertices)


if __name__ == "__main__":
    main()
