"""Export to ONNX as libavd/pipeline's OpenCV 4.6 DNN importer needs it (docs/models.md): opset 11,
fixed input shapes (batch 1), constant-folded, no Identity nodes (OpenCV 4.6 fails on them), the
contract's input and output names, and a summary of what the file holds (`check`)."""

import collections

import onnx
import torch

OPSET = 11


def strip_identity(model):
    """Removes every Identity node, wiring its consumers (or the graph output) to its input."""
    g = model.graph
    outputs = {o.name for o in g.output}
    removed = 0
    while True:
        ident = next((n for n in g.node if n.op_type == "Identity"), None)
        if ident is None:
            return removed
        src, dst = ident.input[0], ident.output[0]
        if dst in outputs:
            # the graph output keeps its name: the producer of src writes it instead
            for n in g.node:
                for k, name in enumerate(n.output):
                    if name == src:
                        n.output[k] = dst
            for n in g.node:
                if n is ident:
                    continue
                for k, name in enumerate(n.input):
                    if name == src:
                        n.input[k] = dst
        else:
            for n in g.node:
                for k, name in enumerate(n.input):
                    if name == dst:
                        n.input[k] = src
        g.node.remove(ident)
        removed += 1


def export(model, inputs, input_names, output_names, path):
    """inputs: a tuple of example tensors (batch 1) in forward()'s order."""
    model.eval()
    with torch.no_grad():
        torch.onnx.export(model, inputs, path, opset_version=OPSET, do_constant_folding=True,
                          input_names=input_names, output_names=output_names,
                          dynamic_axes=None, training=torch.onnx.TrainingMode.EVAL)
    m = onnx.load(path)
    strip_identity(m)
    # initializers listed as inputs too (older exporters) would read as extra inputs
    init = {t.name for t in m.graph.initializer}
    keep = [i for i in m.graph.input if i.name not in init]
    del m.graph.input[:]
    m.graph.input.extend(keep)
    onnx.checker.check_model(m)
    onnx.save(m, path)
    return check(path)


def _shape(value_info):
    dims = value_info.type.tensor_type.shape.dim
    return [d.dim_value if d.HasField("dim_value") else (d.dim_param or "?") for d in dims]


def check(path):
    """What an ONNX file holds, and the problems OpenCV 4.6 would have with it."""
    m = onnx.load(path)
    onnx.checker.check_model(m)
    opset = max((o.version for o in m.opset_import if o.domain in ("", "ai.onnx")), default=0)
    ops = collections.Counter(n.op_type for n in m.graph.node)
    init = {t.name for t in m.graph.initializer}
    ins = [(i.name, _shape(i)) for i in m.graph.input if i.name not in init]
    outs = [(o.name, _shape(o)) for o in m.graph.output]
    problems = []
    if opset != OPSET:
        problems.append(f"opset {opset}, not {OPSET}")
    if ops.get("Identity"):
        problems.append(f"{ops['Identity']} Identity node(s)")
    for name, shape in ins + outs:
        if any(not isinstance(d, int) or d <= 0 for d in shape):
            problems.append(f"{name} has a dynamic shape {shape}")
    return {"path": str(path), "opset": opset, "inputs": ins, "outputs": outs,
            "nodes": sum(ops.values()), "ops": dict(sorted(ops.items())),
            "parameters": int(sum(_numel(t) for t in m.graph.initializer)), "problems": problems}


def _numel(t):
    n = 1
    for d in t.dims:
        n *= d
    return n
