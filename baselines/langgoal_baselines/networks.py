"""Q-networks of the paper's appendix C, each fusing a goal encoding with the observation.

All take the observation as the env gives it (``image`` ``(B, H, W, C)``
uint8 or float, channels last) and a :class:`~langgoal_baselines.encoders.GoalEncoding`,
and return action values ``(B, n_actions)``.

Choices where appendix C is silent or contradicts itself:

* :class:`KGWSingleNet`: the text gates "the 64 feature maps" with a
  128-unit sigmoid vector right after a 128-channel conv. We gate the last
  conv's 128 maps with the 128-unit vector (the only reading where the sizes
  agree). Convs use padding 1, so 9x9 -> 9 -> 5 -> 5 -> 3. The appendix's
  language LSTM (hidden 128) is the goal encoder's job here (GRU by default,
  section 4.2).
* :class:`KGWComposeNet`: "32 of 3x1 kernel with stride 2" is read as a
  (3, 1) kernel with stride 2 along its length 3 and 1 across, padding
  (1, 0): 9x9 -> 5x9. Stride 2 across a width-1 kernel as well would skip
  every other column of the grid: the agent and the goals there would be
  invisible (measured: such a net had the same Q-values whatever stood in
  columns 1, 3, 5, 7, and did not learn in 950k frames). The attention query is
  the preprocessed observation (flattened) concatenated with the history
  vector, projected to the word-state size; Luong's "general" score
  ``h_s^T W q``. Each of the two gated convs (64 maps, 3x3, stride 2, padding
  1: 5x9 -> 3x5 -> 2x3) has its own sigmoid gate computed from the context vector.
  The history vector also goes into the Q head, next to the gated features
  (the appendix uses it only in the attention query). A goal in KGW-Compose is
  rewarded once, when reached, and the episode goes on, so after "Reach red goal"
  is achieved every action is worth 0 while the grid looks the same as before.
  Through the query alone the net did not learn that (measured: 0.12 MT at 800k
  frames, Q 1.37 for stepping onto the goal, whose true value is 1), and the
  over-valued states made the ``flag`` no-op the greedy choice.
* :class:`DoomNet`: Chaplot et al.'s gated-attention net with a linear Q
  head, no dueling (appendix C): convs 128x8x8/4, 64x4x4/2, 64x4x4/2 (no
  padding; 168x300 -> 8x17), a 64-unit sigmoid gate from the goal summary
  (GRU 256 over 32-d word embeddings), FC 256, LSTM 256, linear Q. It is
  recurrent: ``forward`` takes and returns the LSTM state, and
  ``unroll`` runs it over a sequence of consecutive frames (sequential
  minibatches, appendix E).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from langgoal_baselines.encoders import GoalEncoder, GoalEncoding


def he_init(*modules: nn.Module) -> None:
    """He (Kaiming-normal) weights and zero biases for ReLU layers.

    PyTorch's default init shrinks the signal at every layer; on KGW's sparse
    one-hot grids the features of different states then differ by ~1% after
    four convs, and DQN collapsed to state-independent Q-values (measured).
    """
    for module in modules:
        for m in module.modules():
            if isinstance(m, (nn.Conv2d, nn.Linear)):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
                nn.init.zeros_(m.bias)


def _image(x: torch.Tensor) -> torch.Tensor:
    """Channels-last uint8/float images -> channels-first float."""
    return x.permute(0, 3, 1, 2).float()


class KGWSingleNet(nn.Module):
    """KrazyGrid single-goal gated-attention Q-net (appendix C, "Singleton")."""

    recurrent = False

    def __init__(self, encoder: GoalEncoder, n_actions: int = 4, channels: int = 7, size: int = 9) -> None:
        super().__init__()
        self.encoder = encoder
        self.convs = nn.Sequential(
            nn.Conv2d(channels, 32, 3, 1, 1), nn.ReLU(),
            nn.Conv2d(32, 64, 3, 2, 1), nn.ReLU(),
            nn.Conv2d(64, 64, 3, 1, 1), nn.ReLU(),
            nn.Conv2d(64, 128, 3, 2, 1), nn.ReLU(),
        )
        with torch.no_grad():
            flat = self.convs(torch.zeros(1, channels, size, size)).numel()
        self.gate = nn.Linear(encoder.summary_dim, 128)
        self.head = nn.Sequential(nn.Linear(flat, 256), nn.ReLU(), nn.Linear(256, n_actions))
        he_init(self.convs, self.head[0])

    def forward(self, image: torch.Tensor, goal: GoalEncoding, history: torch.Tensor | None = None) -> torch.Tensor:
        x = self.convs(_image(image))
        x = x * torch.sigmoid(self.gate(goal.summary))[:, :, None, None]
        return self.head(x.flatten(1))


class KGWComposeNet(nn.Module):
    """KrazyGrid compositional Q-net: attention over instruction words queried by the history (appendix C)."""

    recurrent = False

    def __init__(self, encoder: GoalEncoder, n_actions: int = 5, channels: int = 7, size: int = 9, history: int = 6) -> None:
        super().__init__()
        self.encoder = encoder
        self.pre = nn.Sequential(
            nn.Conv2d(channels, 32, 1, 1), nn.ReLU(),
            nn.Conv2d(32, 32, (3, 1), (2, 1), (1, 0)), nn.ReLU(),  # stride 1 across: no column skipped
        )
        with torch.no_grad():
            pre_flat = self.pre(torch.zeros(1, channels, size, size)).numel()
        self.query = nn.Linear(pre_flat + history, encoder.state_dim)
        self.score = nn.Linear(encoder.state_dim, encoder.state_dim, bias=False)  # Luong "general"
        self.conv1 = nn.Conv2d(32, 64, 3, 2, 1)
        self.conv2 = nn.Conv2d(64, 64, 3, 2, 1)
        self.gate1 = nn.Linear(encoder.state_dim, 64)
        self.gate2 = nn.Linear(encoder.state_dim, 64)
        with torch.no_grad():
            flat = self.conv2(self.conv1(self.pre(torch.zeros(1, channels, size, size)))).numel()
        # the history also feeds the Q head (see the module docstring)
        self.head = nn.Sequential(nn.Linear(flat + history, 256), nn.ReLU(), nn.Linear(256, n_actions))
        he_init(self.pre, self.conv1, self.conv2, self.head[0])

    def attend(self, x: torch.Tensor, goal: GoalEncoding, history: torch.Tensor) -> torch.Tensor:
        """Context vector: Luong attention over the word states, queried by (observation, history)."""
        q = self.query(torch.cat([x.flatten(1), history.float()], dim=1))
        scores = torch.einsum("bls,bs->bl", goal.states, self.score(q))
        scores = scores.masked_fill(~goal.mask, float("-inf"))
        return torch.einsum("bl,bls->bs", torch.softmax(scores, dim=1), goal.states)

    def forward(self, image: torch.Tensor, goal: GoalEncoding, history: torch.Tensor | None = None) -> torch.Tensor:
        if history is None:
            raise ValueError("KGWComposeNet needs the observation's 'history' vector")
        x = self.pre(_image(image))
        context = self.attend(x, goal, history)
        x = F.relu(self.conv1(x)) * torch.sigmoid(self.gate1(context))[:, :, None, None]
        x = F.relu(self.conv2(x)) * torch.sigmoid(self.gate2(context))[:, :, None, None]
        return self.head(torch.cat([x.flatten(1), history.float()], dim=1))


class DoomNet(nn.Module):
    """ViZDoom gated-attention recurrent Q-net (appendix C; Chaplot et al. 2018 with a linear Q head)."""

    recurrent = True

    def __init__(self, encoder: GoalEncoder, n_actions: int = 3, height: int = 168, width: int = 300) -> None:
        super().__init__()
        self.encoder = encoder
        self.convs = nn.Sequential(
            nn.Conv2d(3, 128, 8, 4), nn.ReLU(),
            nn.Conv2d(128, 64, 4, 2), nn.ReLU(),
            nn.Conv2d(64, 64, 4, 2), nn.ReLU(),
        )
        with torch.no_grad():
            flat = self.convs(torch.zeros(1, 3, height, width)).numel()
        self.gate = nn.Linear(encoder.summary_dim, 64)
        self.fc = nn.Linear(flat, 256)
        self.lstm = nn.LSTMCell(256, 256)
        self.q = nn.Linear(256, n_actions)
        he_init(self.convs, self.fc)

    def initial_state(self, batch: int, device: torch.device | str = "cpu") -> tuple[torch.Tensor, torch.Tensor]:
        """Zero LSTM state for ``batch`` episodes."""
        z = torch.zeros(batch, 256, device=device)
        return z, z.clone()

    def features(self, image: torch.Tensor, goal: GoalEncoding) -> torch.Tensor:
        x = self.convs(_image(image) / 255.0)
        x = x * torch.sigmoid(self.gate(goal.summary))[:, :, None, None]
        return F.relu(self.fc(x.flatten(1)))

    def forward(self, image: torch.Tensor, goal: GoalEncoding, state: tuple[torch.Tensor, torch.Tensor] | None = None):
        """One step: ``(q (B, A), new_state)``."""
        if state is None:
            state = self.initial_state(image.shape[0], image.device)
        h, c = self.lstm(self.features(image, goal), state)
        return self.q(h), (h, c)

    def unroll(self, images: torch.Tensor, goal: GoalEncoding, starts: torch.Tensor) -> torch.Tensor:
        """Q-values over ``T`` consecutive frames of ``B`` sequences.

        ``images (T, B, H, W, 3)``; ``starts (T, B)`` is true where a new
        episode begins (the LSTM state is reset there); ``goal`` has one row
        per frame, time-major (``T * B`` rows), since a sequence may run into
        an episode with another mission. Returns ``(T, B, A)``.
        """
        steps, batch = images.shape[:2]
        feats = self.features(images.flatten(0, 1), goal).view(steps, batch, -1)
        h, c = self.initial_state(batch, images.device)
        out = []
        for t in range(steps):
            keep = (~starts[t]).float()[:, None]
            h, c = self.lstm(feats[t], (h * keep, c * keep))
            out.append(self.q(h))
        return torch.stack(out)


def make_network(kind: str, encoder_name: str, table, n_actions: int) -> nn.Module:
    """Build appendix C's net for an env kind (``"kgw-single"``, ``"kgw-compose"``, ``"doom"``) with its encoder."""
    from langgoal_baselines.encoders import make_encoder

    if kind == "kgw-single":
        return KGWSingleNet(make_encoder(encoder_name, table, 128), n_actions)
    if kind == "kgw-compose":
        return KGWComposeNet(make_encoder(encoder_name, table, 80, compositional=True), n_actions)
    if kind == "doom":
        return DoomNet(make_encoder(encoder_name, table, 256), n_actions)
    raise ValueError(f"unknown network kind {kind!r}; choose 'kgw-single', 'kgw-compose' or 'doom'")
