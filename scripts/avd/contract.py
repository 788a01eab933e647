"""The tensor contract of the learned models (docs/models.md), in numpy: what a model's inputs are
cut from and how they are scaled. libavd/pipeline/models.cc builds the same tensors in C++ from
the same arrays; the constants here and there must agree (tests/models/ checks both ends).
"""

import math

import cv2
import numpy as np

# -- shared ----------------------------------------------------------------------------------
# Audio is compressed by sign(x)·ln(1 + |x|/AUDIO_REF)/ln(1 + 1/AUDIO_REF): full scale stays 1,
# the noise floor of a quiet room (~1e-3) lands near 0.1, and a far impact (1e-2) near 0.35:
# a small network sees a 60 dB range without a per-window normalisation that would blow up
# silence into something that looks like an impact.
AUDIO_REF = 1e-3
FLOW_GAP_S = 1.0 / 60.0  # flow between the frame and the one this long before it
FLOW_SCALE_PX = 4.0      # flow is stored divided by this (pixels at the model's size)
DIS_PRESET = 0           # cv::DISOpticalFlow ultrafast, on the model-size gray images

# -- MAVNet (paper §IV-A) ---------------------------------------------------------------------
MAVNET_SIZE = 64              # rgb, flow and mask are MAVNET_SIZE x MAVNET_SIZE
MAVNET_AUDIO_SAMPLES = 3200   # 66.7 ms at 48 kHz: the pairs' window (docs/augment.md)

# -- depth regressor (paper §IV-D) -------------------------------------------------------------
DEPTH_SIZE = 64
DEPTH_AUDIO_SAMPLES = 12288   # 256 ms at 48 kHz after the anchor: ranges up to ~85 m
DEPTH_PRE_SAMPLES = 96        # the window starts 2 ms before the anchor (video error, range 0)
DEPTH_HOP = 8                 # the audio branch's stride: one delay bin per 8 samples
DEPTH_CROP_GROW = 2.0         # the crop is a square of this times the box's larger side ...
DEPTH_CROP_MIN_PX = 32        # ... at least this, in the sequence's pixels
AUDIO_RATE = 48000


def compress_audio(x):
    x = np.asarray(x, np.float32)
    return (np.sign(x) * np.log1p(np.abs(x) / AUDIO_REF) / math.log1p(1.0 / AUDIO_REF)).astype(
        np.float32)


def flow_gap_frames(frame_interval_s):
    """Frames between the two images of the flow channel (4 at 240 fps, 1 at 60 fps or less)."""
    return max(1, int(math.floor(FLOW_GAP_S / frame_interval_s + 0.5)))


def _gray(rgb):
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


def flow(prev_rgb, rgb):
    """DIS flow from prev to this image (both already at the model's size), float32 [2, S, S]
    scaled by 1/FLOW_SCALE_PX."""
    dis = cv2.DISOpticalFlow_create(DIS_PRESET)
    f = dis.calc(_gray(prev_rgb), _gray(rgb), None)
    return (np.transpose(f, (2, 0, 1)) / FLOW_SCALE_PX).astype(np.float32)


def resize(img, size, interp=cv2.INTER_AREA):
    return cv2.resize(np.ascontiguousarray(img), (size, size), interpolation=interp)


def rgb_chw(rgb):
    """uint8 [S, S, 3] RGB -> float32 [3, S, S] in 0..1."""
    return (np.transpose(rgb, (2, 0, 1)).astype(np.float32) / np.float32(255.0))


# -- MAVNet inputs -----------------------------------------------------------------------------
def mavnet_inputs(frame, prev_frame, audio_window):
    """rgb [3,S,S], flow [2,S,S], audio [1,3200] from the last frame of a window, the frame
    flow_gap_frames() before it (full size, uint8 RGB) and the raw audio window."""
    cur = resize(frame, MAVNET_SIZE)
    prev = resize(prev_frame, MAVNET_SIZE)
    return {"rgb": rgb_chw(cur), "flow": flow(prev, cur),
            "audio": compress_audio(audio_window)[None, :]}


def mavnet_mask_target(mask01):
    """A 0/1 object mask at full size -> float32 [1, S, S] soft target (area average)."""
    return resize(mask01.astype(np.float32), MAVNET_SIZE)[None]


# -- depth regressor inputs ---------------------------------------------------------------------
def depth_crop(box, width, height):
    """The square crop (x, y, side) around an I_e box (x, y, w, h) in the sequence's pixels; it
    may reach outside the frame (zeros there)."""
    x, y, w, h = box
    side = max(DEPTH_CROP_MIN_PX, int(math.ceil(DEPTH_CROP_GROW * max(w, h))))
    cx, cy = x + w / 2.0, y + h / 2.0
    return int(math.floor(cx - side / 2.0)), int(math.floor(cy - side / 2.0)), side


def cut(img, x, y, side):
    """img[y:y+side, x:x+side] with zeros outside the frame."""
    H, W = img.shape[:2]
    out = np.zeros((side, side) + img.shape[2:], img.dtype)
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + side, W), min(y + side, H)
    if x1 > x0 and y1 > y0:
        out[y0 - y:y1 - y, x0 - x:x1 - x] = img[y0:y1, x0:x1]
    return out


def depth_rgbf(frame_e, prev_frame, box):
    """rgbf [5, S, S]: the object's RGB at I_e and its flow from the frame flow_gap_frames()
    before, cut around its box."""
    H, W = frame_e.shape[:2]
    x, y, side = depth_crop(box, W, H)
    cur = resize(cut(frame_e, x, y, side), DEPTH_SIZE)
    prev = resize(cut(prev_frame, x, y, side), DEPTH_SIZE)
    return np.concatenate([rgb_chw(cur), flow(prev, cur)], axis=0)


def depth_audio_start(t_video_s, t_hw_s, audio_t0_s, rate=AUDIO_RATE):
    """The first sample of the anchored window: the anchor T̂_video + t_hw on the audio clock (a
    sound from range 0), rounded to the sample, less DEPTH_PRE_SAMPLES."""
    return int(math.floor((t_video_s + t_hw_s - audio_t0_s) * rate + 0.5)) - DEPTH_PRE_SAMPLES


def speed_of_sound(temperature_c):
    return 331.3 * math.sqrt(1.0 + temperature_c / 273.15)
