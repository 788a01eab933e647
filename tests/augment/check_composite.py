#!/usr/bin/python3
"""The composite rule as docs/augment.md writes it for h5py users, run on the augment20 fixtures:
the delta dataset composed by the documented snippet must equal the full dataset, byte for byte.

Usage: check_composite.py DOC DELTA_DIR FULL_DIR. Exit 1 naming every sequence that differs.
"""
import re
import sys

import h5py
import numpy as np


def main() -> int:
    doc, delta, full = sys.argv[1:4]
    m = re.search(r"```python\n(import h5py, json, numpy as np, os\ndef compose.*?)```",
                  open(doc).read(), re.S)
    if not m:
        print(f"{doc}: no compose() snippet found")
        return 1
    scope = {}
    exec(m.group(1), scope)  # the documentation's own code, as a user would paste it
    compose = scope["compose"]
    checked, bad = 0, []
    for split in ("train", "val", "test"):
        with h5py.File(f"{full}/{split}.h5", "r") as f:
            for sid, g in f["sequences"].items():
                video, masks, audio = compose(f"{delta}/{split}.h5", sid)
                if not (np.array_equal(video, g["video"][:]) and np.array_equal(masks, g["masks"][:])
                        and np.array_equal(audio, g["audio"][:])):
                    bad.append(f"{split}/{sid}")
                checked += 1
    print(f"check_composite: {checked} sequences, {len(bad)} differ {bad}")
    return 1 if bad or checked == 0 else 0


if __name__ == "__main__":
    sys.exit(main())
