"""The FBDepth suite's Python side (docs/models.md): loaders over the AVD files (avd.data), the
tensor contract of the learned models (avd.contract), the networks (avd.models), training and
ONNX export (avd.train, avd.onnx_export). Import with PYTHONPATH=scripts and /usr/bin/python3
(Debian's python3-torch, python3-h5py, python3-opencv, python3-onnx)."""
