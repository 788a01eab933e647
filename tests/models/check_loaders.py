#!/usr/bin/python3
"""The Python loaders (scripts/avd/data.py) on the fixture datasets:
- a pair read from a delta dataset (composed for its window only) is the pair read from the
  --store full copy of the same run, frame for frame, mask for mask, sample for sample;
- DataLoader with 2 workers gives the items 0 workers give (files opened per worker);
- a dataset pickles after it has read (no open handle travels), and still reads after;
- DepthDataset items have the contract's shapes and their events' ranges; SequenceDataset too;
- pairs cut from one dataset are refused over another;
- check-onnx.py passes the fixture models and fails a model with an Identity node.

  check_loaders.py FIXTURES
"""
import os
import pickle
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.normpath(os.path.join(HERE, "..", "..", "scripts"))
sys.path.insert(0, SCRIPTS)

import numpy as np  # noqa: E402
import onnx  # noqa: E402
import torch  # noqa: E402
from onnx import TensorProto, helper  # noqa: E402

from avd import contract  # noqa: E402
from avd.data import DepthDataset, PairsDataset, SequenceDataset, worker_init  # noqa: E402

failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)


def main():
    fx = sys.argv[1]
    pairs, delta, full = (os.path.join(fx, n) for n in ("pairs20", "augment20-delta", "augment20-full"))
    for split in ("train", "test"):
        d = PairsDataset(pairs, delta, split)
        f = PairsDataset(pairs, full, split, check_dataset=False)
        same = all(np.array_equal(a, b) for i in range(len(d)) for a, b in zip(d.read(i), f.read(i)))
        check(len(d) > 0 and same, f"{split}: {len(d)} pairs from the delta dataset equal the full copy's")
    d = PairsDataset(pairs, delta, "train")
    a = [d[i] for i in range(8)]
    dl = torch.utils.data.DataLoader(torch.utils.data.Subset(d, range(8)), batch_size=None,
                                     num_workers=2, worker_init_fn=worker_init)
    b = list(dl)
    check(all(torch.equal(x[k], y[k]) for x, y in zip(a, b) for k in ("frames", "masks", "audio")),
          "2 DataLoader workers read the items 0 workers read")
    e = pickle.loads(pickle.dumps(d))
    check(torch.equal(e[3]["frames"], a[3]["frames"]), "a dataset that has read pickles and reads again")
    pos = [x for x in a if x["label"] > 0]
    check(all(x["masks"][-1].sum() > 0 for x in pos) and len(pos) > 0,
          "positive pairs show their object in the last frame")
    w = PairsDataset(pairs, delta, "train", frames_wanted=lambda dt: [-1 - contract.flow_gap_frames(dt), -1])
    check(w[0]["frames"].shape[0] == 2 and torch.equal(w[0]["frames"][1], a[0]["frames"][-1]),
          "frames_wanted reads the last frame and the one 1/60 s before")
    try:
        PairsDataset(pairs, os.path.join(fx, "dataset20"), "train")
        check(False, "pairs over another dataset are refused")
    except ValueError as err:
        check("hashes to" in str(err), f"pairs over another dataset are refused: {err}")
    dd = DepthDataset(os.path.join(fx, "dataset20"), "train")
    x = dd[0]
    check(tuple(x["audio"].shape) == (1, contract.DEPTH_AUDIO_SAMPLES) and
          tuple(x["rgbf"].shape) == (5, contract.DEPTH_SIZE, contract.DEPTH_SIZE) and
          abs(float(x["range_m"]) - float(dd.events[0]["range_m"])) < 1e-4,
          f"DepthDataset: {len(dd)} events, contract shapes, the event's range")
    # the anchored window: its onset lies where the delay says (truth t_audio - anchor)
    e0 = dd.events[0]
    delay = e0["t_audio_s"] - e0["t_video_s"] - e0["t_hw_s"]
    k = int(round(delay * 48000)) + contract.DEPTH_PRE_SAMPLES
    a0 = np.expm1(x["audio"][0].abs().numpy() * np.log1p(1 / contract.AUDIO_REF)) * contract.AUDIO_REF
    check(a0[k:k + 240].max() > 2 * a0[:max(k - 48, 1)].max(),
          f"DepthDataset: the sound starts {delay * 1e3:.2f} ms after the anchor, where the window has it")
    s = SequenceDataset(os.path.join(fx, "dataset20"), "test")
    q = s[0]
    check(q["video"].shape[0] == q["video_pts_s"].shape[0] == q["masks"].shape[0] and
          q["audio"].shape[0] > 0, f"SequenceDataset: {len(s)} sequences, {q['video'].shape[0]} frames each")
    models = [os.path.join(fx, "models-tiny", m) for m in ("mavnet.onnx", "depth.onnx", "depth-no-rgbf.onnx")]
    r = subprocess.run([sys.executable, os.path.join(SCRIPTS, "check-onnx.py"), *models],
                       capture_output=True, text=True)
    check(r.returncode == 0 and r.stdout.count("no problems") == 3, "check-onnx.py passes the trained models")
    g = helper.make_graph([helper.make_node("Identity", ["x"], ["y"])], "g",
                          [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 2])],
                          [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 2])])
    bad = os.path.join(fx, "identity.onnx")
    onnx.save(helper.make_model(g, opset_imports=[helper.make_opsetid("", 11)]), bad)
    r = subprocess.run([sys.executable, os.path.join(SCRIPTS, "check-onnx.py"), bad],
                       capture_output=True, text=True)
    check(r.returncode == 1 and "1 Identity node(s)" in r.stdout, f"check-onnx.py fails an Identity node: {r.stdout.strip()}")
    if failures:
        sys.exit(f"{len(failures)} check(s) failed")


if __name__ == "__main__":
    main()
