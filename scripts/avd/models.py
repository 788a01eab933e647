"""The two learned networks of FBDepth, small enough to train on a CPU (docs/models.md).

MAVNet (paper §IV-A): a U-Net-style encoder over RGB + flow, an audio branch (a 1-D conv, then
2-D convs over its channels x time), fused at the bottleneck; outputs the object's mask and the
event relevance (does this audio window hold the onset of this object's impact?).

DepthNet (paper §IV-D): the audio anchored at T_video (a 1-D conv to a channels x time map, two
residual blocks), a small CNN on the object's RGB-F crop at I_e, tiled along time and
concatenated, two more residual blocks; the pooling is a soft-argmax over time (a learned weight
per delay bin, softmax, their expected delay T), so that the fully connected output is
range = v·T: the network finds T_audio, the physics stays d = vT (§III). Without RGB-F (the
paper's ablation, Table IV) the audio branch alone.

Every op exports to ONNX opset 11 in a form OpenCV 4.6's importer runs (Conv, ConvTranspose,
BatchNorm folded, Relu, Sigmoid, Concat, Resize nearest, Softmax, MatMul, Add, Mul, Reshape).
"""

import torch
import torch.nn as nn
import torch.nn.functional as F

from avd import contract


def conv_bn(cin, cout, k=3, stride=1):
    return nn.Sequential(nn.Conv2d(cin, cout, k, stride, k // 2, bias=False),
                         nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class Res(nn.Module):
    """A residual block over a [B, C, 1, L] time map (kernel 1 x k)."""

    def __init__(self, c, k=9):
        super().__init__()
        self.a = nn.Conv2d(c, c, (1, k), 1, (0, k // 2), bias=False)
        self.an = nn.BatchNorm2d(c)
        self.b = nn.Conv2d(c, c, (1, k), 1, (0, k // 2), bias=False)
        self.bn = nn.BatchNorm2d(c)

    def forward(self, x):
        y = F.relu(self.an(self.a(x)))
        return F.relu(x + self.bn(self.b(y)))


class MAVNet(nn.Module):
    def __init__(self, width=16, audio_width=16):
        super().__init__()
        w = width
        s = contract.MAVNET_SIZE
        self.bottleneck = s // 8
        self.e1 = conv_bn(5, w, stride=2)          # 32
        self.e2 = conv_bn(w, 2 * w, stride=2)      # 16
        self.e3 = conv_bn(2 * w, 4 * w, stride=2)  # 8
        # audio: 3200 samples -> 1-D conv (stride 8) -> [aw, 400] -> as a 2-D map [1, aw, 400]
        aw = audio_width
        self.a1 = nn.Conv1d(1, aw, 32, 8, 12)
        self.a2 = conv_bn(1, 8, k=3, stride=2)     # [8, aw/2, 200]
        self.a3 = conv_bn(8, 16, k=3, stride=2)    # [16, aw/4, 100]
        self.a4 = conv_bn(16, 4 * w, k=3, stride=2)
        self.fuse = conv_bn(8 * w, 4 * w)
        self.d3 = conv_bn(4 * w + 4 * w, 2 * w)
        self.d2 = conv_bn(2 * w + 2 * w, w)
        self.d1 = conv_bn(w + w, w)
        self.mask_head = nn.Conv2d(w, 1, 1)
        self.rel_head = nn.Linear(4 * w, 1)

    def audio_features(self, audio):
        a = F.relu(self.a1(audio))                # [B, aw, L]
        a = a.unsqueeze(1)                        # [B, 1, aw, L]
        a = self.a4(self.a3(self.a2(a)))
        return a.mean(dim=(2, 3), keepdim=True)   # [B, 4w, 1, 1]

    def forward(self, rgb, flow, audio):
        x = torch.cat([rgb, flow], dim=1)
        e1 = self.e1(x)
        e2 = self.e2(e1)
        e3 = self.e3(e2)
        a = self.audio_features(audio)
        tiled = F.interpolate(a, size=(self.bottleneck, self.bottleneck), mode="nearest")
        z = self.fuse(torch.cat([e3, tiled], dim=1))
        relevance = torch.sigmoid(self.rel_head(z.mean(dim=(2, 3))))
        u = self.d3(torch.cat([z, e3], dim=1))
        u = F.interpolate(u, scale_factor=2.0, mode="nearest")
        u = self.d2(torch.cat([u, e2], dim=1))
        u = F.interpolate(u, scale_factor=2.0, mode="nearest")
        u = self.d1(torch.cat([u, e1], dim=1))
        u = F.interpolate(u, scale_factor=2.0, mode="nearest")
        mask = torch.sigmoid(self.mask_head(u))
        return mask, relevance


class DepthNet(nn.Module):
    def __init__(self, width=32, rgbf=True):
        super().__init__()
        self.use_rgbf = rgbf
        w = width
        n = contract.DEPTH_AUDIO_SAMPLES
        hop = contract.DEPTH_HOP
        # kernel 4 hops, stride 1 hop, padding 1.5 hops: 12288 samples -> 1536 bins, bin j
        # centred on
        # sample j·hop + hop/2
        self.audio = nn.Conv2d(1, w, (1, 4 * hop), (1, hop), (0, 3 * hop // 2))
        self.r1, self.r2 = Res(w), Res(w)
        fw = w if rgbf else 0
        if rgbf:
            self.v1 = conv_bn(5, 16, stride=2)
            self.v2 = conv_bn(16, 32, stride=2)
            self.v3 = conv_bn(32, fw, stride=2)
        self.r3, self.r4 = Res(w + fw), Res(w + fw)
        self.head = nn.Conv2d(w + fw, 1, 1)
        length = n // hop
        self.length = length
        # the delay of bin j: its centre (j·hop + hop/2) after the window start, less the 2 ms
        # before the anchor; a learned shift on top
        centres = (torch.arange(length, dtype=torch.float32) * hop + hop / 2.0
                   - contract.DEPTH_PRE_SAMPLES) / contract.AUDIO_RATE
        self.register_buffer("delay_s_of_bin", centres.reshape(length, 1))
        self.shift_s = nn.Parameter(torch.zeros(1))

    def forward(self, audio, speed_of_sound_m_s, rgbf=None):
        x = F.relu(self.audio(audio.unsqueeze(1)))   # [B, w, 1, L]
        x = self.r2(self.r1(x))
        if self.use_rgbf:
            v = self.v3(self.v2(self.v1(rgbf))).mean(dim=(2, 3), keepdim=True)
            v = F.interpolate(v, size=(1, self.length), mode="nearest")
            x = torch.cat([x, v], dim=1)
        x = self.r4(self.r3(x))
        logits = self.head(x).reshape(-1, self.length)
        self.last_logits = logits  # for a training loss on the delay bins (train-depth.py)
        p = torch.softmax(logits, dim=1)
        delay_s = torch.matmul(p, self.delay_s_of_bin) + self.shift_s   # [B, 1]
        range_m = delay_s * speed_of_sound_m_s
        return range_m, delay_s
