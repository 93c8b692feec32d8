"""The no-training baseline feature: the velocity field average-pooled to a small grid, flattened.

``[*B, C, X, Y(, Z)]`` -> ``[*B, C * prod(grid)]``, ordered channel first, then x, y(, z)
(``features[..., (c * gx + i) * gy + j]`` is the mean of component ``c`` over block ``(i, j)``),
in m/s times the transform's ``scale``. Blocks follow :func:`torch.nn.functional.adaptive_avg_pool2d`
(/3d), so the field's size need not be a multiple of the grid. Empty cells count as 0 m/s.
"""

from math import prod
from typing import Sequence, Union

import torch
import torch.nn.functional as F

from .transform import FieldFeatureTransform

DEFAULT_POOL_CELLS = 4  #: blocks per axis of the pooled grid


def pool_field(field: torch.Tensor, grid: Sequence[int]) -> torch.Tensor:
    """Average-pool fields ``[*B, C, *spatial]`` to ``[*B, C * prod(grid)]`` (see the module docstring)."""
    d = len(grid)
    if field.dim() < d + 2:
        raise ValueError(f"expected fields [batch..., C, {d} spatial axes], got {tuple(field.shape)}")
    lead, tail = field.shape[: -(d + 1)], field.shape[-(d + 1):]
    pool = {2: F.adaptive_avg_pool2d, 3: F.adaptive_avg_pool3d}[d]
    pooled = pool(field.reshape(-1, *tail), tuple(grid))
    return pooled.reshape(*lead, tail[0] * prod(grid))


class PooledVelocity(FieldFeatureTransform):
    """``fluid_velocity`` average-pooled to ``grid`` blocks per axis as ``fluid_features``.

    ``grid``: blocks per axis, one entry per spatial axis, or an int for ``spatial_dims`` axes.
    Other arguments: see :class:`~fsc_torchrl.features.transform.FieldFeatureTransform`.
    """

    def __init__(self, grid: Union[int, Sequence[int]] = DEFAULT_POOL_CELLS, spatial_dims: int = 2, **kwargs):
        super().__init__(**kwargs)
        cells = [grid] * int(spatial_dims) if isinstance(grid, int) else list(grid)
        if len(cells) not in (2, 3) or any(int(g) != g or g < 1 for g in cells):
            raise ValueError(f"grid must be 2 or 3 positive integers (or one with spatial_dims 2 or 3), "
                             f"got grid={grid!r}, spatial_dims={spatial_dims!r}")
        self.grid = tuple(int(g) for g in cells)

    def feature_dim(self, field_shape: tuple) -> int:
        channels, spatial = field_shape[0], tuple(field_shape[1:])
        if len(spatial) != len(self.grid):
            raise ValueError(f"pooling grid {self.grid} has {len(self.grid)} axes; fields of shape "
                             f"{tuple(field_shape)} have {len(spatial)}")
        if any(g > s for g, s in zip(self.grid, spatial)):
            raise ValueError(f"pooling grid {self.grid} is finer than the field's grid {spatial}")
        return channels * prod(self.grid)

    def features(self, field: torch.Tensor) -> torch.Tensor:
        return pool_field(field, self.grid)

    def __repr__(self) -> str:
        return super().__repr__()[:-1] + f", grid={self.grid})"
