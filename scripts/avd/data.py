"""PyTorch datasets over the AVD files (docs/models.md, "Loaders").

    from avd.data import SequenceDataset, PairsDataset, DepthDataset, worker_init
    ds = PairsDataset("pairs", "avd-aug", "train")
    dl = torch.utils.data.DataLoader(ds, batch_size=32, num_workers=2, worker_init_fn=worker_init)

Every item is a dict of tensors (and a few strings, which DataLoader collates into lists); keys,
shapes and units are listed on each class. Files are opened lazily in each process (see
avd.h5.SplitFile), so the datasets are safe with num_workers > 0.
"""

import hashlib
import json
import math
import os

import numpy as np
import torch
from torch.utils.data import Dataset

from avd import contract
from avd.h5 import SplitFile, _text

SPLITS = ("train", "val", "test")


def worker_init(worker_id):
    """A seed per worker (numpy's and Python's from torch's per-worker seed), so random jitter
    differs between workers and is reproducible for a given DataLoader generator."""
    seed = torch.initial_seed() % (2 ** 32)
    np.random.seed(seed)
    import random
    random.seed(seed)


def file_sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _split_path(dataset_dir, split):
    if split not in SPLITS:
        raise ValueError(f"avd.data: split must be one of {SPLITS}, not {split!r}")
    card = os.path.join(dataset_dir, "dataset.json")
    if not os.path.isfile(card):
        raise FileNotFoundError(f"avd.data: {dataset_dir}: no dataset.json (not an AVD dataset)")
    return os.path.join(dataset_dir, f"{split}.h5")


def _str(col):
    return np.array([_text(v) for v in col])


class SequenceDataset(Dataset):
    """One item per sequence of a split, whole.

    keys: id (str); video uint8 [T, H, W, 3] RGB; video_pts_s float64 [T] (the container's PTS);
    audio float32 [N] (mono); audio_t0_s float64 [] (the time of audio[0] on the audio clock,
    s); audio_rate int64 [] (Hz); masks uint8 [T, H, W] (0 background, 1.. the label of each
    object; zeros when the sequence has none); range_m float64 [] (its lidar range, NaN when
    none); temperature_c float64 []; events: a dict of [E] tensors of the split's /events rows
    for this sequence (t_video_s, t_audio_s in s, frame_e, frame_s, range_m in m, mask_label,
    truth, audible, visible). Sequences differ in length: use batch_size=None or batch_size=1.
    """

    def __init__(self, dataset_dir, split, frames=True, masks=True):
        self.split_file = SplitFile(_split_path(dataset_dir, split))
        self.ids = self.split_file.ids()
        self.with_frames, self.with_masks = frames, masks
        ev = self.split_file.events()
        self._events = {}
        if ev is not None and len(ev):
            seq = _str(ev["sequence"])
            for sid in self.ids:
                self._events[sid] = ev[seq == sid]

    def __len__(self):
        return len(self.ids)

    def __getitem__(self, i):
        sid = self.ids[i]
        g = self.split_file.group(sid)
        pts = g["video_pts"][:]
        a = g.attrs
        rate = int(a["audio_rate"])
        out = {"id": sid, "video_pts_s": torch.from_numpy(pts),
               "audio_t0_s": torch.tensor(float(a["audio_t0_s"]), dtype=torch.float64),
               "audio_rate": torch.tensor(rate),
               "range_m": torch.tensor(float(a.get("range_m", math.nan)), dtype=torch.float64),
               "temperature_c": torch.tensor(float(a.get("temperature_c", 20.0)),
                                             dtype=torch.float64)}
        n_audio = int(a["audio_samples"]) if "audio_samples" in a else None
        if n_audio is None:
            n_audio = (self.split_file._base(g) if "base_file" in a else g)["audio"].shape[0]
        out["audio"] = torch.from_numpy(self.split_file.audio(sid, 0, n_audio))
        if self.with_frames:
            video, masks = self.split_file.frames(sid, np.arange(len(pts)), masks=True)
            out["video"] = torch.from_numpy(video)
            if self.with_masks:
                out["masks"] = torch.from_numpy(masks)
        ev = self._events.get(sid)
        fields = ("t_video_s", "t_audio_s", "frame_e", "frame_s", "range_m", "mask_label",
                  "truth", "audible", "visible")
        out["events"] = {k: torch.from_numpy(np.ascontiguousarray(ev[k])) if ev is not None
                         and k in ev.dtype.names else torch.zeros(0) for k in fields}
        return out


class PairsDataset(Dataset):
    """One item per pair of `avd-augment pairs` (docs/augment.md, "Pairs") in a split, cut from
    the dataset it was made from: only the pair's frames and audio window are read.

    keys: frames uint8 [F, H, W, 3] RGB (F = the pairs' --frames, 20; consecutive, or every
    frame_step-th; or the frames_wanted); masks uint8 [F, H, W] (1 where the pair's object,
    `mask_label`, is; 0
    elsewhere); audio float32 [L] (L = 3200 at 48 kHz, 66.7 ms: raw samples); label float32 []
    (1: the window holds the onset of the shown object's impact); onset_offset int64 [] (the
    onset's sample in the window, -1 for negatives); frame_interval_s float64 [] (mean PTS step
    of the frames); kind (str: positive, hard, silent, easy); sequence (str); index int64 [].

    `frames_wanted` reads only those of the pair's F frames: indices into them (negative from the
    end), or a function of the frames' interval (s) that gives them (MAVNet takes the last and the
    one 1/60 s before it: [-5, -1] at 240 fps, train-mavnet.py's last_two); `transform(item)
    -> item` runs in the worker (e.g. train-mavnet.py's MAVNet inputs).
    """

    def __init__(self, pairs_dir, dataset_dir, split, transform=None, check_dataset=True,
                 frames_wanted=None):
        idx_path = os.path.join(pairs_dir, "pairs.h5")
        meta_path = os.path.join(pairs_dir, "pairs.json")
        if not os.path.isfile(idx_path) or not os.path.isfile(meta_path):
            raise FileNotFoundError(f"avd.data: {pairs_dir}: no pairs.h5/pairs.json "
                                    "(made by avd-augment pairs)")
        self.meta = json.load(open(meta_path))
        split_path = _split_path(dataset_dir, split)
        if check_dataset:
            want = self.meta.get("dataset_sha256")
            have = file_sha256(os.path.join(dataset_dir, "dataset.json"))
            if want and want != have:
                raise ValueError(f"avd.data: {pairs_dir} was cut from a dataset whose card hashes "
                                 f"to {want}; {dataset_dir}/dataset.json hashes to {have}")
        import h5py
        with h5py.File(idx_path, "r") as f:
            p = f["pairs"][:]
        p = p[_str(p["split"]) == split]
        self.pairs = p
        self.sequence = _str(p["sequence"])
        self.audio_sequence = _str(p["audio_sequence"])
        self.kind = _str(p["kind"])
        self.split_file = SplitFile(split_path)
        self.frames = int(self.meta.get("options", {}).get("frames", 20))
        self.window = int(self.meta.get("window_samples") or
                          self.meta.get("options", {}).get("window_samples") or 3200)
        self.transform = transform
        self.frames_wanted = frames_wanted
        self._pts = {}

    def __len__(self):
        return len(self.pairs)

    def _frame_interval(self, sid):
        if sid not in self._pts:
            pts = self.split_file.group(sid)["video_pts"][:]
            self._pts[sid] = float(np.mean(np.diff(pts))) if len(pts) > 1 else 0.0
        return self._pts[sid]

    def _wanted(self, i):
        w = self.frames_wanted
        if w is None:
            return np.arange(self.frames)
        if callable(w):
            w = w(self._frame_interval(self.sequence[i]) * int(self.pairs[i]["frame_step"]))
        return np.array(sorted({int(k) % self.frames for k in w}))

    def read(self, i):
        """The pair's raw arrays (frames, label masks, audio window)."""
        r = self.pairs[i]
        index = int(r["frame0"]) + int(r["frame_step"]) * self._wanted(i)
        frames, labels = self.split_file.frames(self.sequence[i], index, masks=True)
        audio = self.split_file.audio(self.audio_sequence[i], int(r["audio_start"]), self.window)
        return frames, labels, audio

    def __getitem__(self, i):
        r = self.pairs[i]
        frames, labels, audio = self.read(i)
        item = {"frames": torch.from_numpy(frames),
                "masks": torch.from_numpy((labels == r["mask_label"]).astype(np.uint8)),
                "audio": torch.from_numpy(audio),
                "label": torch.tensor(float(r["label"])),
                "onset_offset": torch.tensor(int(r["onset_offset"])),
                "frame_interval_s": torch.tensor(self._frame_interval(self.sequence[i]) *
                                                 int(r["frame_step"]), dtype=torch.float64),
                "kind": self.kind[i], "sequence": self.sequence[i], "index": torch.tensor(i)}
        return self.transform(item) if self.transform else item


class DepthDataset(Dataset):
    """One item per scored event (audible, visible, with a box at I_e) of a split: the depth
    regressor's inputs (docs/models.md) and its target.

    keys: audio float32 [1, 12288] (compressed, contract.compress_audio) from 2 ms before the
    anchor T_video + t_hw on the audio clock; rgbf float32 [5, 64, 64] (RGB in 0..1 and DIS flow
    / 4 px of the object's crop at I_e); speed_of_sound_m_s float32 [1]; range_m float32 [] (the
    target); t_video_s float64 []; material (str); sequence (str).

    T_video is the event's own (exact truth for synthetic sessions; the build's estimate for
    labelled real ones), moved by a Gaussian of `anchor_jitter_s` (the ms level's error, ~0.3 ms:
    train with it, evaluate without). t_hw is the event's truth (`t_hw_s`), or `t_hw_s` given
    here where the dataset has none (real recordings: avd-eval calibrate's).
    """

    def __init__(self, dataset_dir, split, anchor_jitter_s=0.0, t_hw_s=None, seed=0):
        self.split_file = SplitFile(_split_path(dataset_dir, split))
        ev = self.split_file.events()
        if ev is None or len(ev) == 0:
            raise ValueError(f"avd.data: {self.split_file.path}: no events")
        keep = (ev["audible"] > 0) & (ev["visible"] > 0) & (ev["bbox_w"] > 0) & (ev["frame_e"] >= 0)
        self.events = ev[keep]
        self.sequence = _str(self.events["sequence"])
        self.material = _str(self.events["material"])
        self.anchor_jitter_s = anchor_jitter_s
        self.t_hw_s = t_hw_s
        self.seed = seed
        self._attrs = {}
        missing = np.isnan(self.events["t_hw_s"]).any() if "t_hw_s" in ev.dtype.names else True
        if missing and t_hw_s is None:
            raise ValueError(f"avd.data: {self.split_file.path}: events without a truth t_hw_s; "
                             "pass t_hw_s (avd-eval calibrate's)")

    def __len__(self):
        return len(self.events)

    def _seq(self, sid):
        if sid not in self._attrs:
            g = self.split_file.group(sid)
            pts = g["video_pts"][:]
            self._attrs[sid] = (pts, float(g.attrs["audio_t0_s"]), int(g.attrs["audio_rate"]))
        return self._attrs[sid]

    def __getitem__(self, i):
        e = self.events[i]
        sid = self.sequence[i]
        pts, t0, rate = self._seq(sid)
        fe = int(e["frame_e"])
        gap = contract.flow_gap_frames(float(np.mean(np.diff(pts))))
        frames = self.split_file.frames(sid, [max(0, fe - gap), fe])
        box = (int(e["bbox_x"]), int(e["bbox_y"]), int(e["bbox_w"]), int(e["bbox_h"]))
        t_video = float(e["t_video_s"])
        if self.anchor_jitter_s > 0:
            t_video += np.random.normal(0.0, self.anchor_jitter_s)
        t_hw = float(e["t_hw_s"]) if "t_hw_s" in e.dtype.names and np.isfinite(e["t_hw_s"]) \
            else float(self.t_hw_s)
        start = contract.depth_audio_start(t_video, t_hw, t0, rate)
        audio = self.split_file.audio(sid, start, contract.DEPTH_AUDIO_SAMPLES)
        temp = float(e["temperature_c"])
        return {"audio": torch.from_numpy(contract.compress_audio(audio)[None]),
                "rgbf": torch.from_numpy(contract.depth_rgbf(frames[1], frames[0], box)),
                "speed_of_sound_m_s": torch.tensor([contract.speed_of_sound(temp)],
                                                   dtype=torch.float32),
                "range_m": torch.tensor(float(e["range_m"]), dtype=torch.float32),
                "t_video_s": torch.tensor(t_video, dtype=torch.float64),
                "material": self.material[i], "sequence": sid}
