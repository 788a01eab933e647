#!/usr/bin/python3
"""Trains MAVNet and the depth regressor (with and without RGB-F) for a few steps on the tiny
fixture datasets with the real training scripts, exports them, and writes what the C++ parity
test (models_test.cc) compares against: per model a few real items' input tensors (as the Python
loaders build them), PyTorch's outputs on them, and where each item came from (so that C++ can
build the same inputs from the dataset itself).

  make_parity.py PAIRS DATASET_FOR_PAIRS DATASET_FOR_DEPTH OUT
"""
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.normpath(os.path.join(HERE, "..", "..", "scripts"))
sys.path.insert(0, SCRIPTS)

import numpy as np  # noqa: E402
import torch  # noqa: E402

from avd import train  # noqa: E402
from avd.data import DepthDataset, PairsDataset  # noqa: E402
from avd.models import DepthNet, MAVNet  # noqa: E402

ITEMS = 4


def run(args):
    print("+", " ".join(args), flush=True)
    subprocess.run(args, check=True, env={**os.environ, "PYTHONPATH": SCRIPTS})


def dump(out, name, tensors):
    """Raw little-endian float32 files + their shapes."""
    rows = {}
    for k, t in tensors.items():
        a = np.ascontiguousarray(t.detach().numpy() if torch.is_tensor(t) else t, np.float32)
        path = f"{name}.{k}.f32"
        a.tofile(os.path.join(out, path))
        rows[k] = {"file": path, "shape": list(a.shape)}
    return rows


def oracle_mavnet(path):
    """A hand-made network with MAVNet's signature (no training): a window is relevant when its
    compressed audio peaks over 0.35 (a loud sound in it), the mask is where the flow moves by more
    than 0.15 (x 4 px). avd-eval's event-model path is tested with it on real fixture events."""
    from onnx import TensorProto, helper, numpy_helper
    import onnx

    def const(name, v, dtype=np.float32):
        return numpy_helper.from_array(np.array(v, dtype), name)
    n = helper.make_node
    nodes = [n("Abs", ["audio"], ["aa"]), n("ReduceMax", ["aa"], ["amax"], axes=[2], keepdims=1),
             n("Reshape", ["amax", "shape11"], ["amax2"]), n("Sub", ["amax2", "athr"], ["ad"]),
             n("Mul", ["ad", "gain"], ["az"]),
             n("ReduceMean", ["rgb"], ["rm"], axes=[1, 2, 3], keepdims=1),  # rgb used, times 0
             n("Reshape", ["rm", "shape11"], ["rm2"]), n("Mul", ["rm2", "zero"], ["rz"]),
             n("Add", ["az", "rz"], ["rel_logit"]), n("Sigmoid", ["rel_logit"], ["relevance"]),
             n("Abs", ["flow"], ["fa"]), n("ReduceSum", ["fa"], ["fs"], axes=[1], keepdims=1),
             n("Sub", ["fs", "fthr"], ["fd"]), n("Mul", ["fd", "gain"], ["fz"]),
             n("Sigmoid", ["fz"], ["mask"])]
    init = [const("athr", 0.35), const("gain", 40.0), const("zero", 0.0), const("fthr", 0.15),
            const("shape11", [1, 1], np.int64)]
    vi = helper.make_tensor_value_info
    g = helper.make_graph(nodes, "oracle", [vi("rgb", TensorProto.FLOAT, [1, 3, 64, 64]),
                                            vi("flow", TensorProto.FLOAT, [1, 2, 64, 64]),
                                            vi("audio", TensorProto.FLOAT, [1, 1, 3200])],
                          [vi("mask", TensorProto.FLOAT, [1, 1, 64, 64]),
                           vi("relevance", TensorProto.FLOAT, [1, 1])], init)
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 11)])
    onnx.checker.check_model(m)
    onnx.save(m, path)


def first_split(make):
    for split in ("train", "val", "test"):
        try:
            ds = make(split)
        except (ValueError, FileNotFoundError):
            continue
        if len(ds):
            return split, ds
    sys.exit("make_parity: no split with items")


def main():
    pairs, pairs_dataset, depth_dataset, out = sys.argv[1:5]
    os.makedirs(out, exist_ok=True)
    py = sys.executable
    steps = ["--max-steps", "2", "--epochs", "1", "--workers", "0", "--batch", "4"]
    # MAVNet a little longer: avd-eval's test needs masks it can find an object in
    run([py, os.path.join(SCRIPTS, "train-mavnet.py"), "--pairs", pairs, "--dataset", pairs_dataset,
         "--out", os.path.join(out, "mavnet.onnx"), "--small", "--max-steps", "60", "--epochs", "30",
         "--no-early-stop", "--workers", "0", "--batch", "8"])
    run([py, os.path.join(SCRIPTS, "train-depth.py"), "--dataset", depth_dataset,
         "--out", os.path.join(out, "depth.onnx"), "--small", *steps])
    run([py, os.path.join(SCRIPTS, "train-depth.py"), "--dataset", depth_dataset, "--no-rgbf",
         "--out", os.path.join(out, "depth-no-rgbf.onnx"), "--small", *steps])
    sys.path.insert(0, SCRIPTS)
    import importlib.util
    spec = importlib.util.spec_from_file_location("train_mavnet",
                                                  os.path.join(SCRIPTS, "train-mavnet.py"))
    tm = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tm)
    index = {"models": {}}

    card = json.load(open(os.path.join(out, "mavnet.card.json")))
    m = MAVNet(width=card["config"]["width"])
    m.load_state_dict(torch.load(train.weights_path(os.path.join(out, "mavnet.onnx"))))
    m.eval()
    split, ds = first_split(lambda s: PairsDataset(pairs, pairs_dataset, s))
    items = []
    for i in range(min(ITEMS, len(ds))):
        raw = ds[i]
        x = tm.to_inputs(raw)
        with torch.no_grad():
            mask, rel = m(x["rgb"][None], x["flow"][None], x["audio"][None])
        r = ds.pairs[i]
        frames = int(ds.frames)
        last = int(r["frame0"]) + int(r["frame_step"]) * (frames - 1)
        from avd import contract
        gap = contract.flow_gap_frames(float(raw["frame_interval_s"]))
        prev = int(r["frame0"]) + int(r["frame_step"]) * max(0, frames - 1 - gap)
        items.append({"split": split, "sequence": ds.sequence[i],
                      "audio_sequence": ds.audio_sequence[i], "frame": last, "prev_frame": prev,
                      "audio_start": int(r["audio_start"]),
                      "inputs": dump(out, f"mavnet.{i}", {k: x[k][None] for k in
                                                          ("rgb", "flow", "audio")}),
                      "outputs": dump(out, f"mavnet.{i}.out", {"mask": mask, "relevance": rel})})
    index["models"]["mavnet"] = {"onnx": "mavnet.onnx", "dataset": os.path.abspath(pairs_dataset),
                                 "items": items}

    for name, rgbf in (("depth", True), ("depth-no-rgbf", False)):
        card = json.load(open(os.path.join(out, f"{name}.card.json")))
        d = DepthNet(width=card["config"]["width"], rgbf=rgbf)
        d.load_state_dict(torch.load(train.weights_path(os.path.join(out, f"{name}.onnx"))))
        d.eval()
        split, ds = first_split(lambda s: DepthDataset(depth_dataset, s))
        items = []
        for i in range(min(ITEMS, len(ds))):
            x = ds[i]
            e = ds.events[i]
            with torch.no_grad():
                rng, delay = d(x["audio"][None], x["speed_of_sound_m_s"][None],
                               x["rgbf"][None] if rgbf else None)
            ins = {"audio": x["audio"][None], "speed_of_sound_m_s": x["speed_of_sound_m_s"][None]}
            if rgbf:
                ins["rgbf"] = x["rgbf"][None]
            items.append({"split": split, "sequence": ds.sequence[i],
                          "t_video_s": float(e["t_video_s"]), "t_hw_s": float(e["t_hw_s"]),
                          "frame_e": int(e["frame_e"]),
                          "box": [int(e["bbox_x"]), int(e["bbox_y"]), int(e["bbox_w"]),
                                  int(e["bbox_h"])],
                          "inputs": dump(out, f"{name}.{i}", ins),
                          "outputs": dump(out, f"{name}.{i}.out",
                                          {"range_m": rng, "delay_s": delay})})
        index["models"][name] = {"onnx": f"{name}.onnx", "dataset": os.path.abspath(depth_dataset),
                                 "items": items}
    oracle_mavnet(os.path.join(out, "oracle.onnx"))
    with open(os.path.join(out, "parity.json"), "w") as f:
        json.dump(index, f, indent=1)
    print(f"make_parity: {sum(len(v['items']) for v in index['models'].values())} items -> {out}")


if __name__ == "__main__":
    main()
