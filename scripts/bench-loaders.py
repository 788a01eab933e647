#!/usr/bin/python3
"""Loader speed (issue 13, acceptance 3): pairs per second from avd.data.PairsDataset with 0 and
2 DataLoader workers, against plain h5py reads of the same arrays (each pair's frames, masks and
audio window, read by index from an already open file) in the same run, same pairs, same order.

  PYTHONPATH=scripts /usr/bin/python3 scripts/bench-loaders.py --pairs P --dataset D [--n 2000]
"""
import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import h5py  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from avd.data import PairsDataset, worker_init  # noqa: E402


def plain(ds, order, path):
    """The same arrays by hand: one open file, the pair's slices."""
    f = h5py.File(path, "r")
    seqs = f["sequences"]
    n = 0
    t0 = time.perf_counter()
    for i in order:
        r = ds.pairs[i]
        g = seqs[ds.sequence[i]]
        f0, step = int(r["frame0"]), int(r["frame_step"])
        sl = slice(f0, f0 + step * ds.frames, step)
        v = g["video"][sl]
        m = (g["masks"][sl] == r["mask_label"]).astype(np.uint8)
        a0 = int(r["audio_start"])
        a = seqs[ds.audio_sequence[i]]["audio"][a0:a0 + ds.window]
        n += v.shape[0] + m.shape[0] + a.shape[0]
    return time.perf_counter() - t0


def loader(ds, order, workers):
    sub = torch.utils.data.Subset(ds, list(order))
    dl = torch.utils.data.DataLoader(sub, batch_size=16, num_workers=workers,
                                     worker_init_fn=worker_init, shuffle=False)
    t0 = time.perf_counter()
    count = 0
    for b in dl:
        count += len(b["label"])
    assert count == len(order)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--pairs", required=True)
    ap.add_argument("--dataset", required=True, help="a dataset stored whole (avd-build's)")
    ap.add_argument("--split", default="train")
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--json")
    a = ap.parse_args()
    ds = PairsDataset(a.pairs, a.dataset, a.split)
    rng = np.random.default_rng(0)
    order = rng.permutation(len(ds))[:a.n]
    path = os.path.join(a.dataset, f"{a.split}.h5")
    # one pass first so that the page cache holds the file for every reader alike
    plain(ds, order, path)
    t_plain = plain(ds, order, path)
    t0 = loader(ds, order, 0)
    t2 = loader(ds, order, 2)
    n = len(order)
    res = {"pairs": n, "plain_pairs_s": n / t_plain, "workers0_pairs_s": n / t0,
           "workers2_pairs_s": n / t2, "ratio_workers0": t_plain / t0, "ratio_workers2": t_plain / t2}
    print(f"bench-loaders: {n} pairs ({a.split}): plain h5py {n / t_plain:.0f} pairs/s; "
          f"PairsDataset 0 workers {n / t0:.0f} pairs/s ({t_plain / t0:.2f}x), "
          f"2 workers {n / t2:.0f} pairs/s ({t_plain / t2:.2f}x)")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
