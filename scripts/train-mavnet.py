#!/usr/bin/python3
"""Trains MAVNet (paper §IV-A) on the event pairs of `avd-augment pairs` and exports it to ONNX
for `avd-eval run --event-model` (docs/models.md).

  PYTHONPATH=scripts /usr/bin/python3 scripts/train-mavnet.py --pairs P --dataset D \
      --out models/mavnet.onnx --small

Loss BCE(mask) + λ·BCE(relevance); the mask term only on positives (the window's sound is the
shown object's: on a negative there is no "object of this sound" to segment). Writes
mavnet.onnx, mavnet.card.json (data hash, config, val metrics, curve) and mavnet.curve.png.
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402

from avd import contract, train  # noqa: E402
from avd.data import PairsDataset  # noqa: E402
from avd.models import MAVNet  # noqa: E402

PRESETS = {"small": {"epochs": 12, "batch": 32, "lr": 2e-3, "width": 16, "patience": 3},
           "full": {"epochs": 60, "batch": 32, "lr": 1e-3, "width": 32, "patience": 8}}


def to_inputs(item):
    """A pair -> MAVNet's tensors (contract.mavnet_inputs: the last frame, its flow from the
    frame 1/60 s before, the compressed audio window) and its targets. The pair's frames are
    either all F or the two of last_two()."""
    frames = item["frames"].numpy()
    if len(frames) == 2:  # read with frames_wanted=last_two
        prev = frames[0]
    else:
        gap = contract.flow_gap_frames(float(item["frame_interval_s"]))
        prev = frames[max(0, len(frames) - 1 - gap)]
    x = contract.mavnet_inputs(frames[-1], prev, item["audio"].numpy())
    return {"rgb": torch.from_numpy(x["rgb"]), "flow": torch.from_numpy(x["flow"]),
            "audio": torch.from_numpy(x["audio"]),
            "mask": torch.from_numpy(contract.mavnet_mask_target(item["masks"].numpy()[-1])),
            "label": item["label"], "kind": item["kind"]}


def last_two(frame_interval_s):
    """The frames a pair's MAVNet inputs need: its last and the one 1/60 s before it."""
    return [-1 - contract.flow_gap_frames(frame_interval_s), -1]


def loss_of(model, batch, lam, mask_pos_weight=5.0):
    """BCE(mask) + λ·BCE(label); the mask's object pixels weigh mask_pos_weight (an object is a
    few % of the frame: unweighted, an empty mask is a cheap minimum)."""
    mask, rel = model(batch["rgb"], batch["flow"], batch["audio"])
    label = batch["label"].float().reshape(-1, 1)
    l_rel = F.binary_cross_entropy(rel, label)
    pos = label.reshape(-1) > 0.5
    if pos.any():
        target = batch["mask"][pos]
        l_mask = F.binary_cross_entropy(mask[pos], target,
                                        weight=1.0 + (mask_pos_weight - 1.0) * target)
    else:
        l_mask = 0 * l_rel
    return l_mask + lam * l_rel, l_mask, l_rel, mask, rel


def evaluate(model, dl, lam, mask_pos_weight):
    tot, n, tp, fp, fn, tn, ious = 0.0, 0, 0, 0, 0, 0, []
    for b in dl:
        loss, _, _, mask, rel = loss_of(model, b, lam, mask_pos_weight)
        k = len(b["label"])
        tot += float(loss) * k
        n += k
        pred = rel.reshape(-1) > 0.5
        lab = b["label"].reshape(-1) > 0.5
        tp += int((pred & lab).sum())
        fp += int((pred & ~lab).sum())
        fn += int((~pred & lab).sum())
        tn += int((~pred & ~lab).sum())
        for m, t in zip(mask[lab], b["mask"][lab]):
            a, c = m[0] > 0.5, t[0] > 0.5
            u = int((a | c).sum())
            ious.append(int((a & c).sum()) / u if u else 1.0)
    return {"loss": tot / max(n, 1), "recall": tp / max(tp + fn, 1),
            "precision": tp / max(tp + fp, 1), "accuracy": (tp + tn) / max(n, 1),
            "mask_iou_median": float(np.median(ious)) if ious else 0.0, "pairs": n}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--pairs", required=True, help="avd-augment pairs output folder")
    ap.add_argument("--dataset", required=True, help="the dataset the pairs were cut from")
    ap.add_argument("--out", required=True, help="model.onnx (card and curve beside it)")
    ap.add_argument("--small", action="store_true", help="the CPU preset (minutes)")
    ap.add_argument("--epochs", type=int)
    ap.add_argument("--batch", type=int)
    ap.add_argument("--lr", type=float)
    ap.add_argument("--width", type=int)
    ap.add_argument("--patience", type=int)
    ap.add_argument("--lambda", dest="lam", type=float, default=1.0, help="weight of BCE(label)")
    ap.add_argument("--mask-pos-weight", type=float, default=5.0,
                    help="weight of the object's pixels in BCE(mask)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=0, help="stop after this many steps (tests)")
    ap.add_argument("--no-early-stop", action="store_true",
                    help="train every epoch and keep the last one's weights")
    ap.add_argument("--max-pairs", type=int, default=0, help="use at most this many train pairs")
    ap.add_argument("--version", action="version", version="train-mavnet 1")
    a = ap.parse_args()
    cfg = dict(PRESETS["small" if a.small else "full"])
    for k in ("epochs", "batch", "lr", "width", "patience"):
        if getattr(a, k) is not None:
            cfg[k] = getattr(a, k)
    cfg.update({"lambda": a.lam, "mask_pos_weight": a.mask_pos_weight, "seed": a.seed,
                "preset": "small" if a.small else "full",
                "max_steps": a.max_steps,
                "early_stop": not a.no_early_stop, "max_pairs": a.max_pairs})
    train.outputs_for(a.out)
    train.seed_everything(a.seed)
    tr = PairsDataset(a.pairs, a.dataset, "train", transform=to_inputs, frames_wanted=last_two)
    va = PairsDataset(a.pairs, a.dataset, "val", transform=to_inputs, frames_wanted=last_two)
    if len(va) == 0:
        va = PairsDataset(a.pairs, a.dataset, "test", transform=to_inputs, frames_wanted=last_two)
        print("train-mavnet: the val split has no pairs: val metrics (and early stopping) are "
              "the test split's", file=sys.stderr)
    if len(tr) == 0:
        sys.exit(f"train-mavnet: {a.pairs}: no train pairs")
    train_set = tr
    if a.max_pairs and len(tr) > a.max_pairs:
        train_set = torch.utils.data.Subset(tr, list(range(a.max_pairs)))
    print(f"train-mavnet: {len(train_set)} train pairs, {len(va)} val pairs, config {cfg}")
    model = MAVNet(width=cfg["width"])
    dl_tr = train.loader(train_set, cfg["batch"], True, a.workers, a.seed)
    dl_va = train.loader(va, cfg["batch"], False, a.workers, a.seed)
    res = train.fit(model, dl_tr, dl_va, lambda m, b: loss_of(m, b, a.lam, a.mask_pos_weight)[0],
                    lambda m, dl: evaluate(m, dl, a.lam, a.mask_pos_weight),
                    cfg["epochs"], cfg["lr"],
                    cfg["patience"], max_steps=a.max_steps,
                    early_stop=not a.no_early_stop)
    onnx_path, _, png = train.outputs_for(a.out)
    train.plot_curve(res["curve"], png, "MAVNet", metric="recall")
    best = res["curve"][res["best_epoch"] - 1]
    card = {"format": "avd-model", "version": 1, "model": "mavnet", "config": cfg,
            "data": train.data_card(a.dataset, a.pairs),
            "train": {k: res[k] for k in ("best_epoch", "epochs_run", "steps", "seconds")},
            "val": {k[4:]: v for k, v in best.items() if k.startswith("val_")},
            "curve": res["curve"], "contract": "docs/models.md#mavnet"}
    s = contract.MAVNET_SIZE
    example = (torch.zeros(1, 3, s, s), torch.zeros(1, 2, s, s),
               torch.zeros(1, 1, contract.MAVNET_AUDIO_SAMPLES))
    path = train.save(model, example, ["rgb", "flow", "audio"], ["mask", "relevance"], onnx_path,
                      card)
    print(f"train-mavnet: best epoch {res['best_epoch']}: val {card['val']} -> {onnx_path}, {path}")


if __name__ == "__main__":
    main()
