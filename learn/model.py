"""The crack classifier: a 1D CNN over half-order lines with three heads.

Input: normalised log half-order amplitudes (channels × K lines) and, with ``use_rpm``, the
normalised reported rpm (off in the shipped configs: it does not extrapolate past the trained speeds).
The convolution runs along the line axis (neighbouring half-orders share resonances and the
crack's line families); a 1×1 convolution narrows them to ``bottleneck`` channels (8 in the
shipped config); they are flattened, not pooled, because *which* line carries energy matters
(in-band vs crack-made lines), and rpm joins before the dense layers (``use_rpm``).

Heads:
- presence: one logit (crack present);
- depth: three quantiles (5%, 50%, 95%) of a/h, trained with the pinball loss on cracked samples;
  split-conformal calibration on the validation split widens [q05, q95] to a 90% interval
  (a study option, ``depth_per_web``: a set of three for each web, the true web's trained and the
  top-1 web's reported, or with ``depth_mixture`` the sets weighted by the location probabilities);
- location: logits over the protocol's webs (the 8 pin-side webs by default), cracked samples.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

QUANTILES = (0.05, 0.5, 0.95)


@dataclass(frozen=True)
class ModelConfig:
    channels: int
    half_orders: int
    webs: int
    width: int = 32
    hidden: int = 128
    dropout: float = 0.1
    bottleneck: int = 0  # > 0: a 1×1 convolution to this many channels before flattening
    use_rpm: bool = True  # True for checkpoints older than the option; TrainConfig (shipped: False) sets it
    hz_rows: int = 0  # > 0: the last rows are a fixed-Hz grid (learn.data.hz_view), read by a branch of their own
    speed_adversary: bool = False  # a head guessing the speed, which the trunk learns to confuse (training only)
    linear_presence: bool = False  # add a linear function of the whole (normalised) input to the presence logit
    depth_per_web: bool = False  # depth quantiles of their own for each web: the true web's trained, the top-1 web's reported
    depth_mixture: bool = False  # with depth_per_web: report and train the webs' quantiles weighted by the location probabilities

    def as_dict(self) -> dict:
        return asdict(self)


class CrackNet(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.features = _conv_stack(cfg.channels - cfg.hz_rows, cfg)
        # A second stack for the fixed-Hz rows: along them a position is a frequency, not an
        # order, so their filters and dense weights must not be the order rows' ones.
        self.hz_features = _conv_stack(cfg.hz_rows, cfg) if cfg.hz_rows else None
        with torch.no_grad():
            flat = self._flat(torch.zeros(1, cfg.channels, cfg.half_orders)).shape[1]
        self.trunk = nn.Sequential(
            nn.Linear(flat + int(cfg.use_rpm), cfg.hidden), nn.GELU(), nn.Dropout(cfg.dropout),
            nn.Linear(cfg.hidden, cfg.hidden), nn.GELU(),
        )
        self.presence = nn.Linear(cfg.hidden, 1)
        # A "wide" path beside the deep one (Cheng et al. 2016, "Wide & deep learning"): past the
        # trained speeds a logistic regression on the same lines loses least AUC of every method
        # (docs/classifier.md, "Every method past the trained speeds"); a linear term in the
        # presence logit lets the network keep that part of the evidence linear. A study option: it
        # halves one seed's drop but costs detection at the trained speeds (docs/classifier.md).
        self.presence_linear = nn.Linear(cfg.channels * cfg.half_orders, 1) if cfg.linear_presence else None
        # With depth_per_web, one set of quantiles for each web: a study of whether the end webs'
        # deep cracks need a sizing of their own (docs/classifier.md, "Depth: a line per web, a
        # head per web"; not shipped).
        self.depth = nn.Linear(cfg.hidden, len(QUANTILES) * (cfg.webs if cfg.depth_per_web else 1))
        self.location = nn.Linear(cfg.hidden, cfg.webs)
        # Adversarial training with the speed as the domain: this head learns to read the speed
        # from the shared features, and the trunk learns to make it guess the mean speed (the
        # "domain confusion" loss of Tzeng et al. 2015, "Simultaneous deep transfer across
        # domains and tasks"), so that the features keep no speed for the other heads to
        # extrapolate. (A gradient reversal, Ganin & Lempitsky 2015, was tried first: with a
        # regression head the trunk maximises an unbounded MSE and the training diverged.)
        self.speed = (nn.Sequential(nn.Linear(cfg.hidden, 64), nn.GELU(), nn.Linear(64, 1))
                      if cfg.speed_adversary else None)

    def _flat(self, x: torch.Tensor) -> torch.Tensor:
        if self.hz_features is None:
            return self.features(x).flatten(1)
        split = x.shape[1] - self.cfg.hz_rows
        return torch.cat([self.features(x[:, :split]).flatten(1), self.hz_features(x[:, split:]).flatten(1)], 1)

    def forward(self, x: torch.Tensor, rpm: torch.Tensor) -> dict[str, torch.Tensor]:
        h = self._flat(x)
        h = self.trunk(torch.cat([h, rpm[:, None]], dim=1) if self.cfg.use_rpm else h)
        q = self.depth(h).view(h.shape[0], -1, len(QUANTILES))
        # Quantiles in order by construction: q50, then non-negative offsets either side.
        mid = q[..., 1]
        depth = torch.stack([mid - nn.functional.softplus(q[..., 0]), mid, mid + nn.functional.softplus(q[..., 2])], -1)
        presence = self.presence(h)[:, 0]
        if self.presence_linear is not None:
            presence = presence + self.presence_linear(x.flatten(1))[:, 0]
        location = self.location(h)
        if self.cfg.depth_per_web and self.cfg.depth_mixture:
            # Weighted by the location head's probabilities (held fixed: the depth loss must not
            # move where the crack is placed), so a crack that cannot be placed is sized by a blend.
            out = {"depth": torch.einsum("nw,nwq->nq", torch.softmax(location.detach(), 1), depth)}
        elif self.cfg.depth_per_web:
            out = {"depth_per_web": depth, "depth": depth[torch.arange(h.shape[0]), location.argmax(1)]}
        else:
            out = {"depth": depth[:, 0]}
        out.update(presence=presence, location=location)
        if self.speed is not None:
            # The head's guess from features it cannot change (its own loss), and its guess with its
            # weights frozen, whose gradient reaches only the trunk (the confusion loss).
            out["speed"] = self.speed(h.detach())[:, 0]
            frozen = {name: p.detach() for name, p in self.speed.named_parameters()}
            out["speed_confusion"] = torch.func.functional_call(self.speed, frozen, (h,))[:, 0]
        return out


def _conv_stack(rows: int, cfg: ModelConfig) -> nn.Sequential:
    w = cfg.width
    stack = nn.Sequential(
        nn.Conv1d(rows, w, 5, padding=2), nn.GELU(),
        nn.Conv1d(w, 2 * w, 5, stride=2, padding=2), nn.GELU(),
        nn.Conv1d(2 * w, 2 * w, 5, stride=2, padding=2), nn.GELU(),
    )
    if cfg.bottleneck:
        # Flattening keeps *which* line carries energy; a narrow 1×1 projection first keeps
        # the dense layer small (2w·K/4 → bottleneck·K/4 inputs), which is where the model
        # overfits: on 17.5k simulations its training loss kept falling for 8 epochs after the
        # validation loss had stopped (docs/classifier.md, "Results on the realistic protocol").
        stack.append(nn.Conv1d(2 * w, cfg.bottleneck, 1))
        stack.append(nn.GELU())
    return stack


def pinball(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean quantile (pinball) loss over QUANTILES; pred (n, 3), target (n,)."""
    q = torch.tensor(QUANTILES, dtype=pred.dtype)
    diff = target[:, None] - pred
    return torch.mean(torch.maximum(q * diff, (q - 1) * diff))
