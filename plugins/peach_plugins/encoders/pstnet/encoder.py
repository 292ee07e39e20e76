"""PSTNet baseline encoder: point spatio-temporal convolutions on the observed frame sequence.

Each context trajectory (K observed frames of P points in D = 2 or 3 dims) is a sequence of
point clouds; four PST convolutions (``pst_conv.PSTConv``) follow the 4-layer variant the
paper uses as its baseline (after the official PSTNet implementation), r = ``radius``:

    layer  in -> mid -> out     radius  temporal kernel  spatial stride  temporal stride  padding
    1      0  -> 16  -> 32      r       1                2               1                (0, 0)
    2      32 -> 48  -> 64      2r      3                2               2                (1, 0)
    3      64 -> 96  -> 128     4r      3                2               1                (1, 0)
    4      128 -> 192 -> 256    4r      1                2               1                (0, 0)

(``-`` in the paper's table: stride 1, no padding.)  Head: max over the points and frames of the
last layer -> ``Linear(256 -> latent_dim)``.  With K = 26 frames of P = 512 points the layers
give 26 x 256, 13 x 128, 12 x 64 and 12 x 32 anchors (frames x points).

Choices beyond the table, all documented where they are made:

* point types: the first layer's ``in = 0`` means coordinates only; we add the one-hot point
  type (``n_point_types`` channels, object / collider) as its input features, so layer 1 is
  ``n_point_types -> 16 -> 32``;
* PSTNet's additive operator (``W_d (x_n - x_a) + W_f f_n``), max spatial pooling, BatchNorm +
  ReLU after the spatial pooling and after the temporal convolution, replicate temporal
  padding, FPS started at index 0 (``fps_start="first"``) and index 0 for an anchor without
  any point within the radius in some frame of its window (``empty_neighbourhood="index0"``),
  which is what the PointNet++ kernels used by the official implementation do;
* frame times (``ContextBatch.pc_time``) are not used: PSTNet sees the frame order only;
* ``position_features=True`` (off by default, as in PSTNet) adds each point's absolute
  coordinates to the first layer's input features (``n_point_types + D`` channels).  PSTNet
  otherwise sees only offsets within a ball, so its latent cannot depend on where the object
  is, nor on its overall extent beyond the largest ball; the option measures whether that
  invariance is what keeps it from a scene's material.

``radius="auto"`` scales r to the clouds the encoder sees: ``radius_per_spacing`` times the
median nearest-neighbour distance of the training clouds (``ModelSpec.point_spacing``, at the
stored ``n_points``), rescaled to ``points_per_frame`` points as a curve (2D scenes: spacing
~ 1/P) or a surface (3D: ~ 1/sqrt(P)).  A fixed r = 0.1 fits the paper's 512-point clouds but
falls below the point spacing of a CPU-size cloud, where most balls would hold one point.

Optional CPU-size subsampling, as in the PEACH encoder: every ``frame_stride``-th observed
frame and an FPS subset of ``points_per_frame`` points per frame.  The sequence must keep at
least 4 frames for the default layers.

Padded contexts (``mask`` False) are not encoded at all (zero latents); this also keeps them out
of the BatchNorm statistics, so they cannot influence the real contexts.  No patch tokens are
returned (``EncoderOutput.tokens`` is None): PSTNet has no space-time tokens for the SDF head.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from peach.data.batch import TaskBatch
from peach.errors import ConfigError, DataError
from peach.interfaces.encoder import ContextEncoder, EncoderOutput
from peach.interfaces.spec import ModelSpec
from peach_plugins.encoders.context_frames import real_context_frames
from peach_plugins.encoders.pstnet.ball_query import EMPTY_MODES
from peach_plugins.encoders.pstnet.pst_conv import FPS_STARTS, PSTConv, fps

# (radius multiple, temporal kernel, spatial stride, temporal stride, temporal padding)
LAYOUT = (
    (1.0, 1, 2, 1, (0, 0)),
    (2.0, 3, 2, 2, (1, 0)),
    (4.0, 3, 2, 1, (1, 0)),
    (4.0, 1, 2, 1, (0, 0)),
)


class PstnetEncoder(ContextEncoder):
    """Point-cloud trajectories ``[B, C, K, P, D]`` -> latents ``[B, C, latent_dim]``."""

    consumes = "points"

    def __init__(
        self,
        spec: ModelSpec,
        radius: float | str = 0.1,
        n_samples: int = 16,
        frame_stride: int = 1,
        points_per_frame: int | None = None,
        n_point_types: int = 2,
        mid_widths: Sequence[int] = (16, 48, 96, 192),
        out_widths: Sequence[int] = (32, 64, 128, 256),
        fps_start: str = "first",
        empty_neighbourhood: str = "index0",
        fps_backend: str = "auto",
        radius_per_spacing: float = 2.0,
        position_features: bool = False,
    ) -> None:
        super().__init__(spec)
        if self.latent_dim <= 0:
            raise ConfigError("the pstnet encoder needs spec.latent_dim > 0")
        if points_per_frame is not None and points_per_frame < 1:
            raise ConfigError(f"points_per_frame must be >= 1 or None, got {points_per_frame}")
        if radius == "auto":
            radius = radius_per_spacing * self.encoder_spacing(spec, points_per_frame)
        if isinstance(radius, str) or radius <= 0:
            raise ConfigError(f"radius must be > 0 or 'auto', got {radius!r}")
        if n_samples < 1 or frame_stride < 1 or n_point_types < 1:
            raise ConfigError("n_samples, frame_stride and n_point_types must be >= 1")
        if len(mid_widths) != len(LAYOUT) or len(out_widths) != len(LAYOUT):
            raise ConfigError(f"mid_widths and out_widths need {len(LAYOUT)} entries each")
        if fps_start not in FPS_STARTS:
            raise ConfigError(f"fps_start must be one of {FPS_STARTS}, got {fps_start!r}")
        if empty_neighbourhood not in EMPTY_MODES:
            raise ConfigError(
                f"empty_neighbourhood must be one of {EMPTY_MODES}, got {empty_neighbourhood!r}"
            )
        self.radius = float(radius)
        self.n_samples = int(n_samples)
        self.frame_stride = int(frame_stride)
        self.points_per_frame = None if points_per_frame is None else int(points_per_frame)
        self.n_point_types = int(n_point_types)
        self.fps_start = fps_start
        self.fps_backend = fps_backend
        self.position_features = bool(position_features)

        layers, in_dim = [], self.n_point_types + (spec.dim if self.position_features else 0)
        for (mult, kt, ss, ts, pad), mid, out in zip(LAYOUT, mid_widths, out_widths, strict=True):
            layers.append(
                PSTConv(
                    spec.dim,
                    in_dim,
                    int(mid),
                    int(out),
                    radius=mult * self.radius,
                    n_samples=self.n_samples,
                    temporal_kernel=kt,
                    spatial_stride=ss,
                    temporal_stride=ts,
                    temporal_padding=pad,
                    fps_start=fps_start,
                    empty_neighbourhood=empty_neighbourhood,
                    fps_backend=fps_backend,
                )
            )
            in_dim = int(out)
        self.layers = nn.ModuleList(layers)
        self.head = nn.Linear(in_dim, self.latent_dim)
        if self.n_frames_out(self.n_frames_in(spec.n_observed)) < 1:
            raise ConfigError(
                f"{spec.n_observed} observed frames with frame_stride {frame_stride} leave "
                f"{self.n_frames_in(spec.n_observed)} frames, too few for the PSTNet layers"
            )

    @staticmethod
    def encoder_spacing(spec: ModelSpec, points_per_frame: int | None) -> float:
        """Median nearest-neighbour distance at the encoder's cloud size (normalised units)."""
        if spec.point_spacing is None or spec.point_spacing <= 0:
            raise ConfigError(
                "encoder.hparams.radius=auto needs the training clouds' point spacing "
                f"(ModelSpec.point_spacing), got {spec.point_spacing}; give radius a number"
            )
        p = spec.n_points if points_per_frame is None else min(points_per_frame, spec.n_points)
        manifold = max(1, spec.dim - 1)  # observed surfaces: curves in 2D, sheets in 3D
        return float(spec.point_spacing * (spec.n_points / p) ** (1.0 / manifold))

    def n_frames_in(self, n_observed: int) -> int:
        """Frames entering the first layer: every ``frame_stride``-th of ``n_observed``."""
        return -(-n_observed // self.frame_stride)

    def n_frames_out(self, n_frames: int) -> int:
        """Frames leaving the last layer for ``n_frames`` entering the first."""
        for layer in self.layers:
            n_frames = layer.n_output_frames(n_frames)
        return n_frames

    def sequences(self, batch: TaskBatch) -> tuple[Tensor, Tensor, Tensor]:
        """The (subsampled) frame sequences of the real contexts: ``pos [G, K', P', D]``,
        ``types [G, K', P']`` and ``rows [G]`` (indices into the flattened ``B * C`` contexts)."""
        f = real_context_frames(
            batch.context,
            self.spec.dim,
            self.frame_stride,
            self.points_per_frame,
            lambda frames, n: fps(frames, n, self.fps_start, self.fps_backend),
        )
        pos, typ, rows = f.pos, f.types, f.rows
        return pos, typ, rows

    def encode_sequences(self, pos: Tensor, types: Tensor) -> Tensor:
        """``pos [G, K, P, D]``, ``types [G, K, P]`` -> latents ``[G, latent_dim]``."""
        if self.n_frames_out(pos.shape[1]) < 1:
            raise DataError(f"{pos.shape[1]} frames are too few for the PSTNet layers")
        onehot = F.one_hot(types.clamp(0, self.n_point_types - 1), self.n_point_types)
        xyz, feat = pos, onehot.to(pos.dtype)
        if self.position_features:
            feat = torch.cat([feat, pos], dim=-1)
        for layer in self.layers:
            xyz, feat = layer(xyz, feat)
        return self.head(feat.amax(dim=(1, 2)))  # max over frames and points

    def forward(self, batch: TaskBatch) -> EncoderOutput:
        b, c = batch.context.mask.shape
        pos, types, rows = self.sequences(batch)
        out = pos.new_zeros(b * c, self.latent_dim)
        if rows.numel() > 0:
            out = out.index_copy(0, rows, self.encode_sequences(pos, types))
        return EncoderOutput(latents=out.reshape(b, c, self.latent_dim))
