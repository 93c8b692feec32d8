"""A convolutional autoencoder of velocity fields ``[C, *grid]`` (2D ``[2, X, Y]``, 3D ``[3, X, Y, Z]``).

Fields are channels first with the spatial axes in x, y(, z) order, as the envs' ``fluid_velocity``
(``field[c, i, j]`` is velocity component ``c`` at node ``(i, j)``); the network never reshapes
between layouts, so axis ``x`` of the input is axis ``x`` of the reconstruction.

The conv stack is planned from the resolution (:func:`plan_levels`): every level halves each axis
that is still longer than ``min_size`` (kernel 4, stride 2) and keeps the others (kernel 3,
stride 1), until every axis is at most ``min_size``; a linear layer maps the small feature map to
the latent. The decoder mirrors it with transposed convolutions whose ``output_padding`` restores
odd sizes exactly, so any resolution round-trips (by default 128x128 -> 8x8, 64x64 -> 8x8, 80x48x32 -> 2x3x4).

The model holds its own preprocessing as buffers, saved with the weights: a boolean boundary
``mask`` over the grid (cells outside the tank walls, where the field is always 0) and a
per-channel ``scale`` (m/s). :meth:`FieldAutoencoder.encode` and :meth:`FieldAutoencoder.decode`
work in physical units; the network sees ``mask * field / scale``.

Built from ``torch.nn`` layers rather than :class:`torchrl.modules.ConvNet`: TorchRL has no
transposed-conv counterpart for the decoder, and the per-axis strides and output paddings that
make encoder and decoder exact mirrors at any resolution are planned here.
"""

from dataclasses import asdict, dataclass
from math import prod
from typing import List, Optional, Sequence, Tuple

import torch
from torch import nn

#: latent size per spatial dimension when none is given (the reference's 128 for 2D, 64 for 3D)
DEFAULT_LATENT_DIM = {2: 128, 3: 64}
#: conv widths and coarsest map per spatial dimension when none are given. 3D: the reference's
#: stack (16, 32, 32, 32) down to <= 4 cells. 2D: wider and stopping at 8x8 (a 64-channel 8x8 map
#: feeds the latent instead of a 32-channel 4x4 one): on the same scoop fields and 600 steps,
#: held-out relative error 0.48 against the reference stack's 0.55 (docs/results/encoders/).
DEFAULT_CHANNELS = {2: (32, 64, 64), 3: (16, 32, 32, 32)}
DEFAULT_MIN_SIZE = {2: 8, 3: 4}
#: the paper's field sizes: 2D tasks at 128^2 (quality "paper"), the 3D balance task at 80x48x32
PAPER_FIELD_SHAPES = {2: (2, 128, 128), 3: (3, 80, 48, 32)}

DOWN_KERNEL, DOWN_STRIDE, KEEP_KERNEL, PADDING = 4, 2, 3, 1  # halve an axis / keep it; same padding


@dataclass(frozen=True)
class AutoencoderConfig:
    """Architecture of a :class:`FieldAutoencoder` (JSON-able through :meth:`to_dict`).

    Parameters
    ----------
    field_shape:
        ``(C, *grid)`` of the fields: channels, then 2 or 3 spatial sizes in x, y(, z) order.
    latent_dim:
        Size of the latent vector; None: :data:`DEFAULT_LATENT_DIM` of the grid's dimension.
    channels:
        Conv widths per resolution level, finest first; the last entry repeats for deeper levels.
        None: :data:`DEFAULT_CHANNELS` of the grid's dimension.
    min_size:
        An axis is halved while it is longer than this (cells of the coarsest feature map).
        None: :data:`DEFAULT_MIN_SIZE` of the grid's dimension.
    negative_slope:
        LeakyReLU slope (the reference's 0.1).
    batch_norm:
        BatchNorm after every conv except the decoder's output layer (as the reference).
    """

    field_shape: Tuple[int, ...]
    latent_dim: Optional[int] = None
    channels: Optional[Tuple[int, ...]] = None
    min_size: Optional[int] = None
    negative_slope: float = 0.1
    batch_norm: bool = True

    def __post_init__(self):
        shape = tuple(self.field_shape)
        if len(shape) not in (3, 4) or any(int(s) != s or s < 1 for s in shape):
            raise ValueError(f"field_shape must be (C, X, Y) or (C, X, Y, Z) of positive integers, got {self.field_shape!r}")
        object.__setattr__(self, "field_shape", tuple(int(s) for s in shape))
        latent = DEFAULT_LATENT_DIM[len(shape) - 1] if self.latent_dim is None else self.latent_dim
        if int(latent) != latent or latent < 1:
            raise ValueError(f"latent_dim must be a positive integer, got {self.latent_dim!r}")
        object.__setattr__(self, "latent_dim", int(latent))
        dim = len(shape) - 1
        channels = tuple(DEFAULT_CHANNELS[dim] if self.channels is None else self.channels)
        if not channels or any(int(c) != c or c < 1 for c in channels):
            raise ValueError(f"channels must be a non-empty sequence of positive integers, got {self.channels!r}")
        object.__setattr__(self, "channels", tuple(int(c) for c in channels))
        min_size = DEFAULT_MIN_SIZE[dim] if self.min_size is None else self.min_size
        if int(min_size) != min_size or min_size < 1:
            raise ValueError(f"min_size must be a positive integer, got {self.min_size!r}")
        object.__setattr__(self, "min_size", int(min_size))
        if not self.negative_slope >= 0:
            raise ValueError(f"negative_slope must be >= 0, got {self.negative_slope!r}")

    @property
    def dim(self) -> int:
        """Spatial dimensions (2 or 3)."""
        return len(self.field_shape) - 1

    @property
    def grid(self) -> Tuple[int, ...]:
        return self.field_shape[1:]

    def to_dict(self) -> dict:
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: dict) -> "AutoencoderConfig":
        valid = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(d) - valid)
        if unknown:
            raise ValueError(f"unknown autoencoder option(s) {unknown}; valid: {sorted(valid)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


@dataclass(frozen=True)
class Level:
    """One resolution level: per-axis stride, kernel and the sizes before/after it."""

    stride: Tuple[int, ...]
    kernel: Tuple[int, ...]
    size_in: Tuple[int, ...]
    size_out: Tuple[int, ...]

    @property
    def output_padding(self) -> Tuple[int, ...]:
        """Extra cells the transposed conv adds to get back ``size_in`` (1 where it was odd)."""
        return tuple(i - (o - 1) * s + 2 * PADDING - k for i, o, s, k in
                     zip(self.size_in, self.size_out, self.stride, self.kernel))


def plan_levels(grid: Sequence[int], min_size: int) -> List[Level]:
    """The conv levels for ``grid``: halve every axis longer than ``min_size`` until none is."""
    levels, size = [], tuple(int(g) for g in grid)
    while max(size) > min_size:
        stride = tuple(DOWN_STRIDE if s > min_size else 1 for s in size)
        kernel = tuple(DOWN_KERNEL if st == DOWN_STRIDE else KEEP_KERNEL for st in stride)
        out = tuple((s + 2 * PADDING - k) // st + 1 for s, k, st in zip(size, kernel, stride))
        levels.append(Level(stride, kernel, size, out))
        size = out
    return levels


def _layers(dim: int):
    conv = {2: nn.Conv2d, 3: nn.Conv3d}[dim]
    deconv = {2: nn.ConvTranspose2d, 3: nn.ConvTranspose3d}[dim]
    norm = {2: nn.BatchNorm2d, 3: nn.BatchNorm3d}[dim]
    return conv, deconv, norm


class FieldAutoencoder(nn.Module):
    """Encoder/decoder of fields ``[..., C, *grid]`` in physical units (m/s), latent ``[..., latent_dim]``.

    Parameters
    ----------
    config:
        The architecture (an :class:`AutoencoderConfig` or its dict).
    mask:
        Boolean ``[*grid]``: True inside the tank (cells that can hold fluid). Default: all True.
    scale:
        Per-channel normalisation ``[C]`` (m/s, positive). Default: ones.
    """

    def __init__(self, config, mask: Optional[torch.Tensor] = None, scale: Optional[torch.Tensor] = None):
        super().__init__()
        if isinstance(config, dict):
            config = AutoencoderConfig.from_dict(config)
        self.config: AutoencoderConfig = config
        c_in, grid = config.field_shape[0], config.grid
        self.levels = plan_levels(grid, config.min_size)
        widths = [config.channels[min(i, len(config.channels) - 1)] for i in range(len(self.levels))]
        conv, deconv, norm = _layers(config.dim)
        act = lambda: nn.LeakyReLU(config.negative_slope)
        bn = lambda ch: norm(ch) if config.batch_norm else nn.Identity()

        enc, ch = [], c_in
        for level, width in zip(self.levels, widths):
            enc += [conv(ch, width, level.kernel, level.stride, PADDING), bn(width), act()]
            ch = width
        self.coarse_shape = (ch,) + (self.levels[-1].size_out if self.levels else tuple(grid))
        flat = prod(self.coarse_shape)
        self.encoder = nn.Sequential(*enc, nn.Flatten(), nn.Linear(flat, config.latent_dim))

        # no activation after the linear layer when it is the output layer (no conv level)
        dec = [nn.Linear(config.latent_dim, flat)] + ([act()] if self.levels else []) + [
            nn.Unflatten(1, self.coarse_shape)]
        for i in reversed(range(len(self.levels))):
            level, out_ch = self.levels[i], (widths[i - 1] if i > 0 else c_in)
            dec.append(deconv(widths[i], out_ch, level.kernel, level.stride, PADDING, level.output_padding))
            if i > 0:
                dec += [bn(out_ch), act()]
        self.decoder = nn.Sequential(*dec)

        self.metadata: dict = {}  # what a checkpoint says about the model (errors, data set)
        self.register_buffer("mask", torch.ones(grid, dtype=torch.bool))
        self.register_buffer("scale", torch.ones(c_in))
        self.set_normalization(scale=scale, mask=mask)

    # -- preprocessing ----------------------------------------------------------------------------
    @property
    def field_shape(self) -> Tuple[int, ...]:
        return self.config.field_shape

    @property
    def latent_dim(self) -> int:
        return self.config.latent_dim

    def set_normalization(self, scale: Optional[torch.Tensor] = None, mask: Optional[torch.Tensor] = None) -> None:
        """Replace the per-channel ``scale`` ``[C]`` (m/s) and/or the boundary ``mask`` ``[*grid]``."""
        if scale is not None:
            scale = torch.as_tensor(scale, dtype=torch.float32).reshape(-1)
            if scale.shape != self.scale.shape or not bool(torch.isfinite(scale).all() and (scale > 0).all()):
                raise ValueError(f"scale must be {self.field_shape[0]} finite positive numbers, got {scale.tolist()}")
            self.scale.copy_(scale)
        if mask is not None:
            mask = torch.as_tensor(mask)
            if tuple(mask.shape) != self.config.grid:
                raise ValueError(f"mask must have the grid shape {self.config.grid}, got {tuple(mask.shape)}")
            self.mask.copy_(mask.to(torch.bool))

    def _check_field(self, field: torch.Tensor) -> None:
        n = len(self.field_shape)
        if field.dim() < n + 1 or tuple(field.shape[-n:]) != self.field_shape:
            raise ValueError(f"expected fields [batch..., {', '.join(map(str, self.field_shape))}], "
                             f"got {tuple(field.shape)}")

    def _channel_view(self, t: torch.Tensor) -> torch.Tensor:
        return t.reshape((-1,) + (1,) * self.config.dim)

    def normalize(self, field: torch.Tensor) -> torch.Tensor:
        """Physical field -> network input: boundary zeroed, each channel divided by its scale."""
        return field * self.mask / self._channel_view(self.scale)

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        """Network output -> physical field (m/s), zero outside the tank."""
        return x * self._channel_view(self.scale) * self.mask

    # -- the network on normalised data (training) ---------------------------------------------
    def encode_normalized(self, x: torch.Tensor) -> torch.Tensor:
        """``[B, C, *grid]`` normalised -> ``[B, latent_dim]``."""
        return self.encoder(x)

    def decode_normalized(self, z: torch.Tensor) -> torch.Tensor:
        """``[B, latent_dim]`` -> ``[B, C, *grid]`` normalised (masked)."""
        return self.decoder(z) * self.mask

    # -- physical units ------------------------------------------------------------------------
    def encode(self, field: torch.Tensor) -> torch.Tensor:
        """Fields ``[..., C, *grid]`` (m/s) -> latents ``[..., latent_dim]``."""
        self._check_field(field)
        lead = field.shape[: field.dim() - len(self.field_shape)]
        x = self.normalize(field.reshape((-1,) + self.field_shape).to(self.scale.dtype))
        return self.encode_normalized(x).reshape(*lead, self.latent_dim)

    def decode(self, latent: torch.Tensor) -> torch.Tensor:
        """Latents ``[..., latent_dim]`` -> fields ``[..., C, *grid]`` (m/s, zero outside the tank)."""
        if latent.dim() < 2 or latent.shape[-1] != self.latent_dim:
            raise ValueError(f"expected latents [batch..., {self.latent_dim}], got {tuple(latent.shape)}")
        lead = latent.shape[:-1]
        x = self.decode_normalized(latent.reshape(-1, self.latent_dim))
        return self.denormalize(x).reshape(*lead, *self.field_shape)

    def forward(self, field: torch.Tensor) -> torch.Tensor:
        """The reconstruction of ``field`` ``[..., C, *grid]`` (m/s)."""
        return self.decode(self.encode(field))


def make_autoencoder(field_shape: Sequence[int], latent_dim: Optional[int] = None, **options) -> FieldAutoencoder:
    """A fresh :class:`FieldAutoencoder` for fields ``field_shape`` (``options``: :class:`AutoencoderConfig`)."""
    return FieldAutoencoder(AutoencoderConfig(tuple(field_shape), latent_dim, **options))
