"""Enhancement networks (PyTorch). All take and return (B, 3, H, W) RGB in [0, 1].

- :class:`MiniRes`: the paper's architecture as described — three Enhancement Modules in
  sequence, each a 3x3x32 conv + 3x3 max-pool, three MiniRes blocks (ResBlocks without
  batch norm, 32 channels) with a shortcut from the first block to the third, and a conv
  to 3 channels; the input image is concatenated to the inputs of modules 2 and 3.
  Returns the outputs of all three modules (the loss supervises each).
- :class:`MiniResRef`: the authors' released variant, layer for layer as their Keras
  weights have it (``../shared/README.md``): 27 convs, 508,233 parameters.
- :class:`FastEnhancer` (``fast`` = ``default``): our design for real time on a CPU. A small
  encoder-decoder sees the image at 1/4 resolution and predicts, per pixel of that grid, an
  affine colour transform (3x3 matrix + offset); the transform is upsampled bilinearly
  and applied to the full-resolution image, and a two-layer full-resolution branch adds
  back fine detail. The film's damage is mostly smooth (a veil and a contrast loss whose
  strength varies slowly over the image), which a smooth affine map inverts, while people
  keep their native-resolution detail.
- :class:`AODNet` (``aodnet``): Li et al., "AOD-Net: All-in-One Dehazing Network", ICCV
  2017 — five small convs (kernels 1/3/5/7/3) with concatenations estimate K(x), and
  J = K·I − K + b (b = 1); 1,761 parameters. A baseline of the paper.
- :class:`MBLLEN` (``mbllen``): Lv et al., "MBLLEN: Low-light Image/Video Enhancement Using
  CNNs", BMVC 2018 — ten 3x3x32 feature-extraction convs, each feeding an enhancement
  module (an 8-channel encoder-decoder of valid 5x5 convs and transposed convs), the ten
  outputs fused by a 1x1 conv; 450,171 parameters. A baseline of the paper.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from ..registry import Registry


def conv3(cin: int, cout: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, 3, stride=stride, padding=1)


# ------------------------------------------------------------------------------ MiniRes


class MiniResBlock(nn.Module):
    """A ResBlock without batch norm: x + conv(ReLU(conv(x))), then ReLU."""

    def __init__(self, ch: int = 32) -> None:
        super().__init__()
        self.c1, self.c2 = conv3(ch, ch), conv3(ch, ch)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.c2(F.relu(self.c1(x))))


class EnhancementModule(nn.Module):
    """conv 3x3x32 + max-pool 3x3 (stride 1), three MiniRes blocks with a shortcut from the
    first to the third, conv to 3 channels."""

    def __init__(self, cin: int, ch: int = 32) -> None:
        super().__init__()
        self.head = conv3(cin, ch)
        self.b1, self.b2, self.b3 = MiniResBlock(ch), MiniResBlock(ch), MiniResBlock(ch)
        self.tail = conv3(ch, 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a = F.max_pool2d(F.relu(self.head(x)), 3, stride=1, padding=1)
        r1 = self.b1(a)
        r2 = self.b2(r1)
        r3 = self.b3(r2) + r1  # the shortcut from the first block to the third
        return self.tail(r3)


class MiniRes(nn.Module):
    """The paper's network: three Enhancement Modules; modules 2 and 3 also see the input."""

    def __init__(self, ch: int = 32) -> None:
        super().__init__()
        self.m1 = EnhancementModule(3, ch)
        self.m2 = EnhancementModule(6, ch)
        self.m3 = EnhancementModule(6, ch)

    def forward_all(self, x: torch.Tensor) -> list[torch.Tensor]:
        o1 = self.m1(x)
        o2 = self.m2(torch.cat([o1, x], 1))
        o3 = self.m3(torch.cat([o2, x], 1))
        return [o1, o2, o3]

    def forward(self, x: torch.Tensor, all_outputs: bool = False):
        outs = self.forward_all(x)
        return outs if all_outputs else outs[-1]


# ------------------------------------------------------------------------------ MiniRes (released)


class RefStage(nn.Module):
    """One stage of the authors' released network (9 convs), as read off their weights."""

    def __init__(self, cin: int) -> None:
        super().__init__()
        self.c1 = conv3(cin, 32)
        self.r1a, self.r1b = conv3(32, 32), conv3(32, 32)
        self.r2a, self.r2b = conv3(32, 32), conv3(32, 32)
        self.r3a, self.r3b = conv3(32, 64), conv3(64, 64)
        self.c8 = conv3(128, 64)
        self.c9 = conv3(64, 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a = F.max_pool2d(F.relu(self.c1(x)), 3, stride=1, padding=1)
        r1 = F.relu(a + self.r1b(F.relu(self.r1a(a))))
        r2 = F.relu(r1 + self.r2b(F.relu(self.r2a(r1))))
        r3 = F.relu(torch.cat([r2, r1, self.r3b(F.relu(self.r3a(r2)))], 1))
        return self.c9(self.c8(r3))

    def convs(self) -> list[nn.Conv2d]:
        return [self.c1, self.r1a, self.r1b, self.r2a, self.r2b, self.r3a, self.r3b, self.c8, self.c9]


class MiniResRef(nn.Module):
    """The authors' released MiniRes (Keras ``model_6``), 508,233 parameters.

    Works on their value range: input scaled to [−1, 1]; the output is stretched per
    channel to [0, 1] by the caller (see :mod:`shadowpose.enhance.reference`).
    """

    def __init__(self) -> None:
        super().__init__()
        self.s0, self.s1, self.s2 = RefStage(3), RefStage(6), RefStage(6)

    def forward_all(self, x: torch.Tensor) -> list[torch.Tensor]:
        o0 = self.s0(x)
        o1 = self.s1(torch.cat([o0, x], 1))
        o2 = self.s2(torch.cat([o1, x], 1))
        return [o0, o1, o2]

    def forward(self, x: torch.Tensor, all_outputs: bool = False):
        outs = self.forward_all(x)
        return outs if all_outputs else outs[-1]

    def convs(self) -> list[nn.Conv2d]:
        """The 27 convs in the order of the Keras layers conv2d_1 … conv2d_27."""
        return self.s0.convs() + self.s1.convs() + self.s2.convs()


# ------------------------------------------------------------------------------ fast


class FastEnhancer(nn.Module):
    """Low-resolution affine colour transform + full-resolution detail (see module docstring).

    Args:
        width: channels of the low-resolution encoder's first level (doubling twice).
        stride: how much coarser the transform's grid is than the image.
        detail: channels of the full-resolution detail branch (0 disables it).
    """

    def __init__(self, width: int = 24, stride: int = 4, detail: int = 8) -> None:
        super().__init__()
        w = width
        self.stride = stride
        self.e0 = conv3(3, w)
        self.e1 = conv3(w, 2 * w, 2)
        self.e2 = conv3(2 * w, 4 * w, 2)
        self.e3 = conv3(4 * w, 4 * w, 2)
        self.glob = nn.Linear(4 * w, 4 * w)
        self.d2 = conv3(4 * w, 2 * w)
        self.d1 = conv3(2 * w, w)
        self.d0 = conv3(w, w)
        self.coef = nn.Conv2d(w, 12, 1)
        nn.init.zeros_(self.coef.weight)
        nn.init.zeros_(self.coef.bias)   # starts as the identity transform
        self.detail = None
        if detail:
            self.detail = nn.Sequential(conv3(3, detail), nn.ReLU(inplace=True), conv3(detail, 3))
            nn.init.zeros_(self.detail[2].weight)
            nn.init.zeros_(self.detail[2].bias)
        self.register_buffer("eye", torch.eye(3).reshape(1, 9, 1, 1), persistent=False)

    def coefficients(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 12, h, w) transform on the coarse grid: 3x3 matrix (row-major) and offset."""
        # ceil(H/s) x ceil(W/s) box averages (partial boxes at the border average what they hold)
        small = F.avg_pool2d(x, self.stride, ceil_mode=True)
        e0 = F.relu(self.e0(small))
        e1 = F.relu(self.e1(e0))
        e2 = F.relu(self.e2(e1))
        e3 = F.relu(self.e3(e2))
        e3 = e3 + self.glob(e3.mean(dim=(2, 3)))[:, :, None, None]   # global context: exposure, veil
        d2 = F.relu(self.d2(F.interpolate(e3, size=e2.shape[-2:], mode="bilinear", align_corners=False) + e2))
        d1 = F.relu(self.d1(F.interpolate(d2, size=e1.shape[-2:], mode="bilinear", align_corners=False) + e1))
        d0 = F.relu(self.d0(F.interpolate(d1, size=e0.shape[-2:], mode="bilinear", align_corners=False) + e0))
        c = self.coef(d0)
        return torch.cat([c[:, :9] + self.eye, c[:, 9:]], 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, _, h, w = x.shape
        c = F.interpolate(self.coefficients(x), size=(h, w), mode="bilinear", align_corners=False)
        m = c[:, :9].reshape(b, 3, 3, h, w)
        out = (m * x[:, None]).sum(dim=2) + c[:, 9:]
        if self.detail is not None:
            out = out + self.detail(x)
        return out


# ------------------------------------------------------------------------------ baselines


class AODNet(nn.Module):
    """AOD-Net (Li et al. 2017): J = ReLU(K(I)·I − K(I) + b), 1,761 parameters."""

    def __init__(self, b: float = 1.0) -> None:
        super().__init__()
        self.c1 = nn.Conv2d(3, 3, 1)
        self.c2 = nn.Conv2d(3, 3, 3, padding=1)
        self.c3 = nn.Conv2d(6, 3, 5, padding=2)
        self.c4 = nn.Conv2d(6, 3, 7, padding=3)
        self.c5 = nn.Conv2d(12, 3, 3, padding=1)
        self.b = b

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x1 = F.relu(self.c1(x))
        x2 = F.relu(self.c2(x1))
        x3 = F.relu(self.c3(torch.cat([x1, x2], 1)))
        x4 = F.relu(self.c4(torch.cat([x2, x3], 1)))
        k = F.relu(self.c5(torch.cat([x1, x2, x3, x4], 1)))
        return F.relu(k * x - k + self.b)


class MBLLENModule(nn.Module):
    """MBLLEN's enhancement module: conv 3x3, three valid kxk convs (c, 2c, 4c), three
    transposed kxk convs back (2c, c, 3): the output has the input's size."""

    def __init__(self, cin: int = 32, ch: int = 8, k: int = 5) -> None:
        super().__init__()
        self.layers = nn.ModuleList([
            nn.Conv2d(cin, ch, 3, padding=1), nn.Conv2d(ch, ch, k), nn.Conv2d(ch, 2 * ch, k), nn.Conv2d(2 * ch, 4 * ch, k),
            nn.ConvTranspose2d(4 * ch, 2 * ch, k), nn.ConvTranspose2d(2 * ch, ch, k), nn.ConvTranspose2d(ch, 3, k)])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for layer in self.layers:
            x = F.relu(layer(x))
        return x


class MBLLEN(nn.Module):
    """MBLLEN (Lv et al. 2018): 10 feature convs → 10 enhancement modules → 1x1 fusion.

    The valid convolutions need inputs of at least 13x13; smaller ones are padded
    (replicate) and cropped back.
    """

    def __init__(self, features: int = 32, ch: int = 8, k: int = 5, branches: int = 10) -> None:
        super().__init__()
        self.fem = nn.ModuleList([nn.Conv2d(3 if i == 0 else features, features, 3, padding=1) for i in range(branches)])
        self.em = nn.ModuleList([MBLLENModule(features, ch, k) for _ in range(branches)])
        self.fuse = nn.Conv2d(3 * branches, 3, 1)
        self.min_size = 3 * (k - 1) + 1

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        ph, pw = max(0, self.min_size - h), max(0, self.min_size - w)
        if ph or pw:
            x = F.pad(x, (0, pw, 0, ph), mode="replicate")
        f, outs = x, []
        for conv, em in zip(self.fem, self.em):
            f = F.relu(conv(f))
            outs.append(em(f))
        return F.relu(self.fuse(torch.cat(outs, 1)))[..., :h, :w]


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def count_macs(model: nn.Module, height: int = 256, width: int = 256) -> int:
    """Multiply-accumulates of convolutions and linear layers for one image (forward hooks)."""
    total = 0

    def conv_hook(mod, inp, out):
        nonlocal total
        k = mod.kernel_size[0] * mod.kernel_size[1] * (mod.in_channels // mod.groups)
        total += out.numel() // out.shape[0] * k

    def lin_hook(mod, inp, out):
        nonlocal total
        total += mod.in_features * mod.out_features

    hooks = [m.register_forward_hook(conv_hook) for m in model.modules() if isinstance(m, nn.Conv2d)]
    hooks += [m.register_forward_hook(lin_hook) for m in model.modules() if isinstance(m, nn.Linear)]
    with torch.no_grad():
        model(torch.zeros(1, 3, height, width))
    for h in hooks:
        h.remove()
    return total


#: The enhancement networks by architecture name (``create_model(name, **kwargs)``).
ARCHITECTURES = Registry("architecture")
ARCHITECTURES.add("fast", FastEnhancer, "our real-time network: low-resolution affine colour transform + detail")
ARCHITECTURES.add("minires", MiniRes, "the paper's MiniRes, as its text describes it")
ARCHITECTURES.add("minires-ref", MiniResRef, "the authors' released MiniRes variant")
ARCHITECTURES.add("aodnet", AODNet, "AOD-Net, Li et al. 2017")
ARCHITECTURES.add("mbllen", MBLLEN, "MBLLEN, Lv et al. 2018")


def create_model(name: str, **kwargs) -> nn.Module:
    """An untrained network by architecture name (``default`` is ``fast``)."""
    return ARCHITECTURES.create("fast" if name == "default" else name, **kwargs)


#: The most parameters an enhancer may have: the largest of ours has 0.5 million; a hundred
#: times that is a setting gone wrong, not a network a CPU trains or runs on camera frames.
MAX_PARAMETERS = 50_000_000


def check_architecture(name: str, kwargs: dict, side: int = 256) -> None:
    """Raise ``ValueError`` naming the problem when the network ``name`` cannot be built with
    ``kwargs`` or does not map a ``side`` x ``side`` image to one of its size: whole-number
    arguments must be positive, numbers finite, the network at most :data:`MAX_PARAMETERS`.
    The network is built and run on PyTorch's meta device: shapes only, no memory, no time."""
    import inspect
    import math

    factory = ARCHITECTURES.get("fast" if name == "default" else name).factory
    params = inspect.signature(factory).parameters
    for key, value in kwargs.items():
        kind = params[key].annotation if key in params else None
        if kind in ("int", int) and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise ValueError(f"{key} = {value!r}: {name} takes a positive whole number here")
        if kind in ("float", float) and (isinstance(value, bool) or not isinstance(value, (int, float))
                                         or not math.isfinite(value)):
            raise ValueError(f"{key} = {value!r}: {name} takes a finite number here")
    try:
        with torch.device("meta"):
            net = create_model(name, **kwargs)
            size = sum(p.numel() for p in net.parameters())
            if size > MAX_PARAMETERS:
                raise ValueError(f"{name} with {kwargs} has {size / 1e6:.0f} million parameters (at most "
                                 f"{MAX_PARAMETERS // 1_000_000} million)")
            out = net(torch.empty(1, 3, side, side))
    except (TypeError, RuntimeError, ZeroDivisionError, OverflowError) as exc:
        raise ValueError(f"{name} cannot be built with {kwargs} ({(str(exc).splitlines() or [''])[0]})") from None
    out = out[-1] if isinstance(out, (list, tuple)) else out
    if tuple(out.shape) != (1, 3, side, side):
        raise ValueError(f"{name} with {kwargs} turns a {side}x{side} image into {tuple(out.shape[1:])}")
