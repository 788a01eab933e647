#!/usr/bin/python3
"""Reads a whole AVD dataset with plain h5py, as a user's training script would.

Usage: check_dataset.py DATASET_DIR. Prints one JSON object with what it read; exit 1 on any
inconsistency."""
import json
import math
import sys

import h5py
import numpy as np

root = sys.argv[1]
card = json.load(open(f"{root}/dataset.json"))
out = {"splits": {}, "sequences": {}, "problems": []}
seen = {}
for split in ("train", "val", "test"):
    with h5py.File(f"{root}/{split}.h5", "r") as f:
        assert f.attrs["format"] == "avd-dataset", f.attrs["format"]
        seqs = f["sequences"]
        out["splits"][split] = {"sequences": len(seqs), "events": int(f["events"].shape[0])}
        for sid, g in seqs.items():
            if sid in seen:
                out["problems"].append(f"{sid} in {seen[sid]} and {split}")
            seen[sid] = split
            video = g["video"]
            t, h, w, c = video.shape
            first = video[0]
            last = video[t - 1]
            pts = g["video_pts"][:]
            audio = g["audio"][:]
            if c != 3 or first.dtype != np.uint8:
                out["problems"].append(f"{sid}: video is {video.shape} {first.dtype}")
            if not np.all(np.diff(pts) > 0):
                out["problems"].append(f"{sid}: video_pts not increasing")
            if audio.dtype != np.float32 or audio.ndim != 1:
                out["problems"].append(f"{sid}: audio is {audio.dtype} {audio.shape}")
            masks = int("masks" in g)
            if masks and g["masks"].shape != (t, h, w):
                out["problems"].append(f"{sid}: masks {g['masks'].shape} vs video {video.shape}")
            out["sequences"][sid] = {
                "split": split,
                "frames": int(t),
                "size": [int(w), int(h)],
                "range_m": float(g.attrs["range_m"]),
                "range_sigma_m": float(g.attrs["range_sigma_m"]),
                "depth_m": float(g.attrs["depth_m"]),
                "material": str(g.attrs["material"]),
                "object": str(g.attrs["object"]),
                "clip": str(g.attrs["clip"]),
                "audio_rate": int(g.attrs["audio_rate"]),
                "audio_seconds": float(audio.shape[0]) / int(g.attrs["audio_rate"]),
                "zed_depth_m": None if math.isnan(g.attrs["zed_depth_m"]) else float(g.attrs["zed_depth_m"]),
                "masks": masks,
                "mean_first_frame": float(first.mean()),
                "mean_first_frame_channels": [float(first[..., k].mean()) for k in range(c)],
                "mean_last_frame": float(last.mean()),
                "mask_pixels": int(g["masks"][t // 2].sum()) if masks else 0,
            }
        ev = f["events"][:]
        for row in ev:
            sid = row["sequence"].decode()
            if sid not in seqs:
                out["problems"].append(f"event of {sid} in {split} but no such sequence")
for s in card["sequences"]:
    if seen.get(s["id"]) != s["split"]:
        out["problems"].append(f"card says {s['id']} is in {s['split']}, the files say {seen.get(s['id'])}")
print(json.dumps(out))
sys.exit(1 if out["problems"] else 0)
