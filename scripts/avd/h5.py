"""Reading AVD split files (docs/dataset.md, docs/augment.md) one window at a time.

A split file is opened lazily, once per process: h5py handles do not survive fork() or
pickling, so a Dataset that holds a `SplitFile` can be handed to DataLoader workers, and each
worker opens its own handle on its first read (the pid is checked on every access). Delta
sequences of avd-augment are composed for the frames and samples asked for only, with the
composite rule of docs/augment.md (the same integers and float32 sums as libavd/dataset/delta.h).
"""

import os

import h5py
import numpy as np

# One frame chunk of a 224 x 224 RGB sequence is 150 KB; a pair reads 20 frames, their masks and
# a few patches. 64 MiB of chunk cache per open file holds a pair's chunks and the base's with
# room to spare (h5py's default, 1 MiB, would evict a frame's chunk before its neighbour).
CHUNK_CACHE_BYTES = 64 << 20
CHUNK_CACHE_SLOTS = 10007


class SplitFile:
    """One `<split>.h5` of a dataset, opened on first use in each process."""

    def __init__(self, path):
        self.path = os.path.abspath(path)
        if not os.path.isfile(self.path):
            raise FileNotFoundError(f"avd.data: {self.path}: no such split file")
        self._pid = None
        self._file = None
        self._bases = {}

    def __getstate__(self):  # never pickle an open handle
        return {"path": self.path}

    def __setstate__(self, state):
        self.__init__(state["path"])

    @property
    def file(self):
        if self._pid != os.getpid():
            self._file = h5py.File(self.path, "r", rdcc_nbytes=CHUNK_CACHE_BYTES,
                                   rdcc_nslots=CHUNK_CACHE_SLOTS)
            self._bases = {}
            self._pid = os.getpid()
        return self._file

    def group(self, sid):
        try:
            return self.file["sequences"][sid]
        except KeyError:
            raise KeyError(f"avd.data: {self.path}: no sequence {sid}") from None

    def ids(self):
        return sorted(self.file["sequences"].keys())

    def events(self):
        f = self.file
        return f["events"][:] if "events" in f else None

    def _base(self, g):
        """The base sequence's group of a delta sequence (its own file, opened once)."""
        rel = _text(g.attrs["base_file"])
        path = os.path.normpath(os.path.join(os.path.dirname(self.path), rel))
        if path not in self._bases:
            self._bases[path] = SplitFile(path)
        return self._bases[path].group(_text(g.attrs["base_sequence"]))

    # -- windows ------------------------------------------------------------------------------
    def frames(self, sid, index, masks=False):
        """Frames `index` (sorted ints) as uint8 [n, H, W, 3] RGB, and their label masks
        (uint8 [n, H, W]: 0 background, 1 the base's object, 2.. pasted ones) when asked."""
        g = self.group(sid)
        index = np.asarray(index, dtype=np.int64)
        delta = _text(g.attrs.get("store", "full")) == "delta"
        src = self._base(g) if delta else g
        video = _take(src["video"], index)
        mask = _take(src["masks"], index) if masks and "masks" in src else None
        if masks and mask is None:
            mask = np.zeros(video.shape[:3], np.uint8)
        if delta and "objects" in g:
            for k in sorted(g["objects"]):
                _paste_object(g["objects"][k], index, video, mask)
        return (video, mask) if masks else video

    def audio(self, sid, start, n):
        """Samples [start, start + n) of the sequence's audio (float32; zeros outside it)."""
        g = self.group(sid)
        delta = _text(g.attrs.get("store", "full")) == "delta"
        src = self._base(g) if delta else g
        out = _audio_window(src["audio"], start, n)
        if delta:
            if "sounds" in g:
                for k in sorted(g["sounds"]):
                    s = g["sounds"][k]
                    off = int(s.attrs["offset"]) - start
                    length = s["samples"].shape[0]
                    lo, hi = max(0, -off), min(length, n - off)
                    if hi > lo:
                        # cut at the end of the base's audio, as the composite rule does
                        total = src["audio"].shape[0]
                        hi = min(hi, total - int(s.attrs["offset"]))
                        if hi > lo:
                            x = s["samples"][lo:hi]
                            out[off + lo:off + hi] += np.float32(s.attrs["gain"]) * x
            scale = np.float32(g.attrs.get("audio_scale", 1.0))
            if scale != 1:
                out *= scale
        return out


def _text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


def _take(ds, index):
    """ds[index] for sorted indices, read as one contiguous slice when they are."""
    if len(index) == 0:
        return np.zeros((0,) + ds.shape[1:], ds.dtype)
    lo, hi = int(index[0]), int(index[-1]) + 1
    if hi - lo == len(index):
        return ds[lo:hi]
    return np.stack([ds[int(i)] for i in index])


def _audio_window(ds, start, n):
    out = np.zeros(n, np.float32)
    lo, hi = max(0, start), min(ds.shape[0], start + n)
    if hi > lo:
        out[lo - start:hi - start] = ds[lo:hi]
    return out


def _patches(o, lo, hi, xy):
    """An object's patches lo .. hi-1 as RGBA uint8 [n, h, w, 4], undoing the previous-frame
    coding from the start of their chain (the last patch at or before lo whose place differs
    from the one before it, which is stored as it is)."""
    coded = _text(o.attrs.get("rgb_coding", "")) == "previous-frame"
    j = lo
    if coded:
        while j > 0 and (xy[j] == xy[j - 1]).all():
            j -= 1
    rgb = o["rgb"][j:hi]
    if coded:
        for m in range(1, len(rgb)):
            if (xy[j + m] == xy[j + m - 1]).all():
                rgb[m] += rgb[m - 1]  # uint8 wraps: the difference modulo 256
    return np.concatenate([rgb[lo - j:], o["alpha"][lo:hi][..., None]], axis=-1)


def _paste_object(o, index, video, mask):
    f0 = int(o.attrs["frame0"])
    count = o["rgb"].shape[0]
    inside = [(row, int(t) - f0) for row, t in enumerate(index) if 0 <= int(t) - f0 < count]
    if not inside:
        return
    label = int(o.attrs["label"])
    xy = o["xy"][:]
    lo, hi = inside[0][1], inside[-1][1] + 1
    patches = _patches(o, lo, hi, xy)
    H, W = video.shape[1:3]
    for row, i in inside:
        p = patches[i - lo]
        x, y = int(xy[i][0]), int(xy[i][1])
        x0, y0 = max(x, 0), max(y, 0)
        x1, y1 = min(x + p.shape[1], W), min(y + p.shape[0], H)
        if x1 <= x0 or y1 <= y0:
            continue
        q = p[y0 - y:y1 - y, x0 - x:x1 - x].astype(np.uint32)
        a = q[..., 3:4]
        v = video[row, y0:y1, x0:x1].astype(np.uint32)
        video[row, y0:y1, x0:x1] = ((v * (255 - a) + q[..., :3] * a + 127) // 255).astype(np.uint8)
        if mask is not None:
            mask[row, y0:y1, x0:x1][q[..., 3] >= 128] = label
