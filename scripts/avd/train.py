"""What train-mavnet.py and train-depth.py share: the loop with early stopping on val, the
training curve (printed and saved as PNG), the ONNX export and the model card beside it."""

import copy
import json
import os
import sys
import time

import numpy as np
import torch

from avd import onnx_export
from avd.data import file_sha256, worker_init


def loader(ds, batch, shuffle, workers, seed):
    g = torch.Generator()
    g.manual_seed(seed)
    return torch.utils.data.DataLoader(ds, batch_size=batch, shuffle=shuffle, num_workers=workers,
                                       worker_init_fn=worker_init, generator=g,
                                       persistent_workers=workers > 0, drop_last=False)


def fit(model, train_dl, val_dl, step, evaluate, epochs, lr, patience, log=print, max_steps=0,
        early_stop=True):
    """step(model, batch) -> loss tensor; evaluate(model, dl) -> dict with "loss" (lower is
    better) and any metrics. Keeps the weights of the best val loss; stops after `patience`
    epochs without improvement (or after max_steps optimiser steps, for tests). Without
    early_stop: every epoch, and the last one's weights."""
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    best, best_state, best_epoch, since = None, None, -1, 0
    curve = []
    steps = 0
    t0 = time.time()
    for epoch in range(epochs):
        model.train()
        losses = []
        for batch in train_dl:
            opt.zero_grad()
            loss = step(model, batch)
            loss.backward()
            opt.step()
            losses.append(float(loss))
            steps += 1
            if max_steps and steps >= max_steps:
                break
        model.eval()
        with torch.no_grad():
            val = evaluate(model, val_dl)
        row = {"epoch": epoch + 1, "train_loss": float(np.mean(losses)) if losses else None,
               **{f"val_{k}": v for k, v in val.items()}, "seconds": round(time.time() - t0, 1)}
        curve.append(row)
        log("  ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                      for k, v in row.items()))
        if not early_stop:
            best, best_state, best_epoch = val["loss"], copy.deepcopy(model.state_dict()), epoch + 1
        elif best is None or val["loss"] < best:
            best, best_state, best_epoch, since = val["loss"], copy.deepcopy(model.state_dict()), \
                epoch + 1, 0
        else:
            since += 1
            if since >= patience:
                log(f"early stop: val loss has not improved for {patience} epochs")
                break
        if max_steps and steps >= max_steps:
            break
    model.load_state_dict(best_state)
    model.eval()
    return {"curve": curve, "best_epoch": best_epoch, "epochs_run": len(curve), "steps": steps,
            "seconds": round(time.time() - t0, 1)}


def plot_curve(curve, path, title, metric=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ep = [r["epoch"] for r in curve]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(ep, [r["train_loss"] for r in curve], "o-", label="train loss")
    ax.plot(ep, [r["val_loss"] for r in curve], "s-", label="val loss")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss")
    ax.set_title(title)
    if metric:
        ax2 = ax.twinx()
        ax2.plot(ep, [r[f"val_{metric}"] for r in curve], "^--", color="tab:green",
                 label=f"val {metric}")
        ax2.set_ylabel(metric)
        ax2.legend(loc="upper center")
    ax.legend(loc="upper right")
    fig.tight_layout()
    tmp = f"{path}.partial-{os.getpid()}.png"
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, path)


def outputs_for(onnx_path):
    """model.onnx -> (model.onnx, model.card.json, model.curve.png); the PyTorch weights go to
    model.pt (weights_path)."""
    if not onnx_path.endswith(".onnx"):
        sys.exit(f"--out {onnx_path}: must end in .onnx")
    stem = onnx_path[:-len(".onnx")]
    os.makedirs(os.path.dirname(os.path.abspath(onnx_path)), exist_ok=True)
    return onnx_path, stem + ".card.json", stem + ".curve.png"


def weights_path(onnx_path):
    return onnx_path[:-len(".onnx")] + ".pt"


def save(model, example, input_names, output_names, onnx_path, card):
    """Exports (to a temporary name, renamed into place once checked) and writes the card."""
    onnx_path, card_path, _ = outputs_for(onnx_path)
    tmp = f"{onnx_path}.partial-{os.getpid()}.onnx"
    found = onnx_export.export(model, example, input_names, output_names, tmp)
    if found["problems"]:
        os.unlink(tmp)
        sys.exit(f"{onnx_path}: export left problems: {found['problems']}")
    os.replace(tmp, onnx_path)
    tmpw = f"{weights_path(onnx_path)}.partial-{os.getpid()}"
    torch.save(model.state_dict(), tmpw)
    os.replace(tmpw, weights_path(onnx_path))
    card = dict(card)
    card["onnx"] = {"file": os.path.basename(onnx_path), "sha256": file_sha256(onnx_path),
                    "opset": found["opset"], "inputs": found["inputs"],
                    "outputs": found["outputs"], "parameters": found["parameters"]}
    card["torch"] = torch.__version__
    tmpc = f"{card_path}.partial-{os.getpid()}"
    with open(tmpc, "w") as f:
        json.dump(card, f, indent=2, sort_keys=True)
        f.write("\n")
    os.replace(tmpc, card_path)
    return card_path


def data_card(dataset_dir, pairs_dir=None):
    d = {"dataset": os.path.abspath(dataset_dir),
         "dataset_sha256": file_sha256(os.path.join(dataset_dir, "dataset.json"))}
    if pairs_dir:
        d["pairs"] = os.path.abspath(pairs_dir)
        d["pairs_sha256"] = file_sha256(os.path.join(pairs_dir, "pairs.h5"))
    return d


def seed_everything(seed):
    torch.manual_seed(seed)
    np.random.seed(seed)
