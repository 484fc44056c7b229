"""SAM 3D Body through the pyo3 bridge (and tools/sam3d_dump.py): loads the user's install and
returns 3DB's per-person dicts as {key: (shape, flat values)}. Needs a CUDA GPU, the
`sam_3d_body` package (facebookresearch/sam-3d-body) and its checkpoint; each missing piece
raises `MissingPiece` naming it and how to get it.
"""

import numpy as np

REPO = "https://github.com/facebookresearch/sam-3d-body"


class MissingPiece(RuntimeError):
    def __init__(self, missing, fix):
        super().__init__(f"{missing}|{fix}")
        self.missing, self.fix = missing, fix


def load_estimator(checkpoint, mhr_path):
    try:
        import torch
    except ImportError as e:
        raise MissingPiece(f"PyTorch ({e})", f"install PyTorch with CUDA and sam-3d-body ({REPO}, INSTALL.md) in the interpreter mimic embeds, or run tools/sam3d_dump.py on a GPU machine and pass its file with --backend dump")
    if not torch.cuda.is_available():
        raise MissingPiece("a CUDA GPU (torch.cuda.is_available() is False)", "run on a machine with an NVIDIA GPU, or run tools/sam3d_dump.py there and pass its file here with --backend dump --observations FILE")
    try:
        from sam_3d_body import SAM3DBodyEstimator, load_sam_3d_body
    except ImportError as e:
        raise MissingPiece(f"the sam_3d_body package ({e})", f"git clone {REPO}; pip install -e . (see its INSTALL.md), or set perceive.sam3d_python_path to the checkout")
    model, model_cfg = load_sam_3d_body(checkpoint, device="cuda", mhr_path=mhr_path)
    return SAM3DBodyEstimator(sam_3d_body_model=model, model_cfg=model_cfg)


class Sam3dEstimator:
    def __init__(self, checkpoint, mhr_path):
        self._estimator = load_estimator(checkpoint, mhr_path)

    def detect(self, rgb, width, height):
        frame = np.frombuffer(rgb, dtype=np.uint8).reshape(int(height), int(width), 3).copy()
        people = self._estimator.process_one_image(frame) or []
        out = []
        for person in people:
            row = {}
            for key, value in person.items():
                a = np.asarray(value)
                if a.dtype.kind in "fiub":
                    row[key] = (list(a.shape), a.astype(np.float64).ravel().tolist())
            out.append(row)
        return out
