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

Heads (``head=``): ``"q"`` gives action values (DQN); ``"actor-critic"``
gives a :class:`PolicyValue` (action logits and a state value, A3C) from the
same body. The KGW nets keep their FC 256 and put an actor and a critic
layer on it. On the Doom net it is Chaplot et al.'s A3C head
(``DeepRL-Grounding/models.py``): a 32-d embedding of the episode's step
(1 on the first action) concatenated with the LSTM output, then linear
actor and critic layers; the step count travels in the recurrent state.
The heads' initial weights follow that code (normalised columns, std 0.01
for the actor so the first policy is near uniform, 1.0 for the critic); the
bodies keep the He initialisation above.

``frame=(H, W)`` (Doom) shrinks each frame to ``H x W`` by area averaging,
rounded back to uint8 (:meth:`DoomNet.shrink`), inside the forward pass, so
an agent trained on small frames is evaluated on the protocol's full frames
with the same preprocessing. A frame that already has the agent's size is
taken as shrunk: training loops shrink each frame once, when it is played,
and store it small (rounding makes that bit-identical to shrinking later).
"""

from __future__ import annotations

from typing import NamedTuple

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


def shrink_by_blocks(image: torch.Tensor, kh: int, kw: int) -> torch.Tensor:
    """Channels-last uint8 frames ``(..., H, W, C)`` area-averaged over ``kh x kw`` blocks, rounded to uint8.

    Bit for bit what ``F.interpolate(mode="area")`` then ``round`` (half to even) gives where the sizes
    divide: the block sums are exact integers and the rounding is done on them in integers, with no
    float copy. A block's ``kw`` pixels lie side by side in memory, so the frame is viewed as
    ``(H/kh, kh, W/kw, kw*C)`` and summed over contiguous slices (Doom's 168x300 frames to the default
    84x150: 1.5 ms for 16 frames, one thread, against 4.1 for the strided float version it replaced and
    9-11 for pooling; tests/test_doom_dqn.py holds it to the pooled result, ties included).
    """
    *lead, h, w, c = image.shape
    n = kh * kw
    wide = torch.int16 if n * 255 + n < 2**15 else torch.int32
    x = image.reshape(-1, h // kh, kh, w // kw, kw * c).to(wide)
    rows = x[:, :, 0] + x[:, :, 1] if kh > 1 else x[:, :, 0]
    for i in range(2, kh):
        rows += x[:, :, i]
    total = rows[..., :c] + rows[..., c:2 * c] if kw > 1 else rows
    for j in range(2, kw):
        total += rows[..., j * c:(j + 1) * c]
    # round(total / n), ties to even, in integers: t = q n + r rounds up iff r > n/2, or r == n/2 and q is odd
    if n & (n - 1) == 0:  # a power of two (2x2 blocks, the default frame): shifts
        bits = n.bit_length() - 1
        total += n // 2 - 1 + ((total >> bits) & 1) if n > 1 else 0
        out = total >> bits
    else:
        total += n // 2 if n % 2 else n // 2 - 1 + (total // n) % 2
        out = total // n
    return out.to(torch.uint8).reshape(*lead, h // kh, w // kw, c)


#: Whether :func:`conv_relu_stack` may run each conv and its ReLU as one oneDNN kernel. Off: the modules one by one
#: (the same values bit for bit; the tests compare the two).
FUSED_CONV_RELU = True


def _fusable(x: torch.Tensor) -> bool:
    return (FUSED_CONV_RELU and x.device.type == "cpu" and x.dtype == torch.float32
            and torch.backends.mkldnn.is_available() and torch.backends.mkldnn.enabled
            and not torch.is_autocast_enabled("cpu"))


class _ConvReLU(torch.autograd.Function):
    """``relu(conv2d(x))`` as one oneDNN kernel; its backward is autograd's for the two modules (ReLU's
    ``threshold_backward`` on the saved output, then the convolution's ``convolution_backward``)."""

    @staticmethod
    def forward(ctx, x, weight, bias, stride, padding, dilation, groups):
        out = torch.ops.mkldnn._convolution_pointwise(x, weight, bias, padding, stride, dilation, groups, "relu", [], "")
        ctx.save_for_backward(x, weight, out)
        ctx.conv = (stride, padding, dilation, groups, bias is not None)
        return out

    @staticmethod
    def backward(ctx, grad):
        x, weight, out = ctx.saved_tensors
        stride, padding, dilation, groups, has_bias = ctx.conv
        grad = torch.ops.aten.threshold_backward(grad, out, 0)
        gx, gw, gb = torch.ops.aten.convolution_backward(
            grad, x, weight, [weight.shape[0]] if has_bias else None, stride, padding, dilation, False, [0, 0], groups,
            [ctx.needs_input_grad[0], ctx.needs_input_grad[1], has_bias and ctx.needs_input_grad[2]])
        return gx, gw, gb, None, None, None, None


def conv_relu_stack(convs: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
    """``convs(x)`` for a stack of (Conv2d, ReLU) pairs, each pair as one oneDNN convolution with the ReLU fused
    into it (``torch.ops.mkldnn._convolution_pointwise``: the kernel torch's conv runs, with the ReLU applied to
    its output while that is in cache): the same values and gradients bit for bit, without writing and re-reading
    each layer's pre-activation (the ReLUs were 15% of acting's time: 45 -> ~30 ms per batch of 16 frames at
    84x150, one thread, measured). Under autocast, or without oneDNN, the modules run as they are.
    """
    if not _fusable(x):
        return convs(x)
    for conv in convs[0::2]:
        if torch.is_grad_enabled() and (x.requires_grad or conv.weight.requires_grad):
            x = _ConvReLU.apply(x, conv.weight, conv.bias, conv.stride, conv.padding, conv.dilation, conv.groups)
        else:
            x = torch.ops.mkldnn._convolution_pointwise(x, conv.weight, conv.bias, conv.padding, conv.stride,
                                                        conv.dilation, conv.groups, "relu", [], "")
    return x


HEADS: tuple[str, ...] = ("q", "actor-critic")


class PolicyValue(NamedTuple):
    """Output of an actor-critic head: action ``logits (B, A)`` and state ``value (B,)``."""

    logits: torch.Tensor
    value: torch.Tensor


def action_scores(out: torch.Tensor | PolicyValue) -> torch.Tensor:
    """What a greedy agent maximises: Q-values, or an actor-critic's logits (its most probable action)."""
    return out.logits if isinstance(out, PolicyValue) else out


def normalized_columns_(weight: torch.Tensor, std: float) -> None:
    """Gaussian rows scaled to norm ``std`` (the A3C heads' init in Chaplot et al.'s code)."""
    with torch.no_grad():
        weight.normal_()
        weight.mul_(std / weight.pow(2).sum(1, keepdim=True).sqrt())


class ActorCritic(nn.Module):
    """Actor and critic layers on a shared input (optionally through a hidden ReLU layer first)."""

    def __init__(self, in_features: int, n_actions: int, hidden: int | None = None) -> None:
        super().__init__()
        self.hidden = nn.Sequential(nn.Linear(in_features, hidden), nn.ReLU()) if hidden else nn.Identity()
        width = hidden or in_features
        self.actor = nn.Linear(width, n_actions)
        self.critic = nn.Linear(width, 1)
        normalized_columns_(self.actor.weight, 0.01)
        normalized_columns_(self.critic.weight, 1.0)
        nn.init.zeros_(self.actor.bias)
        nn.init.zeros_(self.critic.bias)

    def forward(self, x: torch.Tensor) -> PolicyValue:
        x = self.hidden(x)
        return PolicyValue(self.actor(x), self.critic(x).squeeze(1))


def kgw_head(kind: str, in_features: int, n_actions: int) -> nn.Module:
    """Appendix C's KGW head on the gated features: FC 256, then Q-values or actor and critic.

    Its FC layer is He-initialised by the net (:func:`hidden_layer`), after the convs, in
    the order the Q-nets always drew their initial weights (same seed, same net).
    """
    if kind == "q":
        return nn.Sequential(nn.Linear(in_features, 256), nn.ReLU(), nn.Linear(256, n_actions))
    if kind == "actor-critic":
        return ActorCritic(in_features, n_actions, hidden=256)
    raise ValueError(f"head={kind!r}; choose one of {HEADS}")


def hidden_layer(head: nn.Module) -> nn.Module:
    """The FC 256 ReLU layer of a :func:`kgw_head`."""
    return head[0] if isinstance(head, nn.Sequential) else head.hidden


class KGWSingleNet(nn.Module):
    """KrazyGrid single-goal gated-attention Q-net (appendix C, "Singleton")."""

    recurrent = False

    def __init__(self, encoder: GoalEncoder, n_actions: int = 4, channels: int = 7, size: int = 9, head: str = "q") -> None:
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
        self.head = kgw_head(head, flat, n_actions)
        he_init(self.convs, hidden_layer(self.head))

    def forward(self, image: torch.Tensor, goal: GoalEncoding, history: torch.Tensor | None = None) -> torch.Tensor | PolicyValue:
        x = self.convs(_image(image))
        x = x * torch.sigmoid(self.gate(goal.summary))[:, :, None, None]
        return self.head(x.flatten(1))


class KGWComposeNet(nn.Module):
    """KrazyGrid compositional Q-net: attention over instruction words queried by the history (appendix C)."""

    recurrent = False

    def __init__(self, encoder: GoalEncoder, n_actions: int = 5, channels: int = 7, size: int = 9, history: int = 6,
                 head: str = "q") -> None:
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
        self.head = kgw_head(head, flat + history, n_actions)
        he_init(self.pre, self.conv1, self.conv2, hidden_layer(self.head))

    def attend(self, x: torch.Tensor, goal: GoalEncoding, history: torch.Tensor) -> torch.Tensor:
        """Context vector: Luong attention over the word states, queried by (observation, history)."""
        q = self.query(torch.cat([x.flatten(1), history.float()], dim=1))
        scores = torch.einsum("bls,bs->bl", goal.states, self.score(q))
        scores = scores.masked_fill(~goal.mask, float("-inf"))
        return torch.einsum("bl,bls->bs", torch.softmax(scores, dim=1), goal.states)

    def forward(self, image: torch.Tensor, goal: GoalEncoding, history: torch.Tensor | None = None) -> torch.Tensor | PolicyValue:
        if history is None:
            raise ValueError("KGWComposeNet needs the observation's 'history' vector")
        x = self.pre(_image(image))
        context = self.attend(x, goal, history)
        x = F.relu(self.conv1(x)) * torch.sigmoid(self.gate1(context))[:, :, None, None]
        x = F.relu(self.conv2(x)) * torch.sigmoid(self.gate2(context))[:, :, None, None]
        return self.head(torch.cat([x.flatten(1), history.float()], dim=1))


class DoomNet(nn.Module):
    """ViZDoom gated-attention recurrent net (appendix C; Chaplot et al. 2018): linear Q head, or their A3C head.

    ``head="q"``: the recurrent state is the LSTM's ``(h, c)``. ``head="actor-critic"``:
    it is ``(h, c, t)``, ``t`` the steps taken in the episode, which the time embedding
    reads (1 on the first action, up to ``max_steps``). ``frame=(H, W)`` shrinks frames
    inside the forward pass (see the module docstring).
    """

    recurrent = True

    def __init__(self, encoder: GoalEncoder, n_actions: int = 3, height: int = 168, width: int = 300, head: str = "q",
                 frame: tuple[int, int] | None = None, max_steps: int = 30) -> None:
        super().__init__()
        if head not in HEADS:
            raise ValueError(f"head={head!r}; choose one of {HEADS}")
        if frame is not None:
            if len(frame) != 2 or not all(isinstance(v, int) and 0 < v for v in frame) or frame[0] > height or frame[1] > width:
                raise ValueError(f"frame={frame!r}; it must be (H, W) with 0 < H <= {height} and 0 < W <= {width} (or None)")
            frame = (int(frame[0]), int(frame[1]))
        self.encoder = encoder
        self.frame = frame
        self.head_kind = head
        self.max_steps = int(max_steps)
        self.convs = nn.Sequential(
            nn.Conv2d(3, 128, 8, 4), nn.ReLU(),
            nn.Conv2d(128, 64, 4, 2), nn.ReLU(),
            nn.Conv2d(64, 64, 4, 2), nn.ReLU(),
        )
        with torch.no_grad():
            flat = self.convs(torch.zeros(1, 3, *(frame or (height, width)))).numel()
        self.gate = nn.Linear(encoder.summary_dim, 64)
        self.fc = nn.Linear(flat, 256)
        self.lstm = nn.LSTMCell(256, 256)
        if head == "q":
            self.q = nn.Linear(256, n_actions)
        else:
            self.time_embedding = nn.Embedding(self.max_steps + 1, 32)
            self.head = ActorCritic(256 + 32, n_actions)
        he_init(self.convs, self.fc)

    @property
    def timed(self) -> bool:
        """Whether the net reads the episode's step (then a time-out is a terminal state for it)."""
        return self.head_kind == "actor-critic"

    def initial_state(self, batch: int, device: torch.device | str = "cpu") -> tuple[torch.Tensor, ...]:
        """The recurrent state at the start of ``batch`` episodes (zeros)."""
        z = torch.zeros(batch, 256, device=device)
        if self.timed:
            return z, z.clone(), torch.zeros(batch, dtype=torch.long, device=device)
        return z, z.clone()

    def reset_state(self, state: tuple[torch.Tensor, ...] | None, starts: torch.Tensor) -> tuple[torch.Tensor, ...] | None:
        """``state`` with the rows where ``starts (B,)`` is true back at the start of an episode."""
        if state is None:
            return None
        return tuple(torch.where(starts.view(-1, *([1] * (s.dim() - 1))), torch.zeros_like(s), s) for s in state)

    def shrink(self, image: torch.Tensor) -> torch.Tensor:
        """Frames ``(..., H, W, 3)`` uint8 at the agent's size: area-averaged to ``frame``, rounded to uint8.

        The identity where ``frame`` is None or the frames already have that size, so a training loop
        can shrink each frame once when it is played and store it small.
        """
        if self.frame is None or tuple(image.shape[-3:-1]) == self.frame:
            return image
        lead = image.shape[:-3]
        (h, w), (fh, fw) = image.shape[-3:-1], self.frame
        if image.dtype == torch.uint8 and h % fh == 0 and w % fw == 0:
            return shrink_by_blocks(image, h // fh, w // fw)
        x = F.interpolate(_image(image.reshape(-1, *image.shape[-3:])), size=self.frame, mode="area")
        return x.round_().to(torch.uint8).permute(0, 2, 3, 1).reshape(*lead, *self.frame, 3)

    def features(self, image: torch.Tensor, goal: GoalEncoding) -> torch.Tensor:
        image = self.shrink(image)
        x = _image(image)
        x = x.div_(255.0) if image.dtype != x.dtype else x / 255.0  # in place where _image made a copy
        x = conv_relu_stack(self.convs, x)
        x = x * torch.sigmoid(self.gate(goal.summary))[:, :, None, None]
        return F.relu(self.fc(x.flatten(1)))

    def _step(self, feats: torch.Tensor, state: tuple[torch.Tensor, ...]):
        h, c = self.lstm(feats, (state[0], state[1]))
        if not self.timed:
            return self.q(h), (h, c)
        t = state[2] + 1
        if int(t.max()) > self.max_steps:
            raise ValueError(f"an episode reached step {int(t.max())}, past the {self.max_steps} steps this net's time "
                             "embedding covers: play it on an env with the step limit it was trained with")
        return self.head(torch.cat([h, self.time_embedding(t)], dim=1)), (h, c, t)

    def forward(self, image: torch.Tensor, goal: GoalEncoding, state: tuple[torch.Tensor, ...] | None = None):
        """One step: ``(q (B, A) or PolicyValue, new_state)``."""
        if state is None:
            state = self.initial_state(image.shape[0], image.device)
        return self._step(self.features(image, goal), state)

    def unroll(self, images: torch.Tensor, goal: GoalEncoding, starts: torch.Tensor,
               state: tuple[torch.Tensor, ...] | None = None) -> torch.Tensor | PolicyValue:
        """Outputs over ``T`` consecutive frames of ``B`` sequences.

        ``images (T, B, H, W, 3)``; ``starts (T, B)`` is true where a new
        episode begins (the state is reset there); ``goal`` has one row
        per frame, time-major (``T * B`` rows), since a sequence may run into
        an episode with another mission; ``state`` is the state before the first
        frame (None: an episode start). Returns Q-values ``(T, B, A)``, or a
        :class:`PolicyValue` of ``(T, B, A)`` logits and ``(T, B)`` values.
        """
        steps, batch = images.shape[:2]
        feats = self.features(images.flatten(0, 1), goal).view(steps, batch, -1)
        state = self.initial_state(batch, images.device) if state is None else state
        h, c = state[0], state[1]
        t = state[2] if self.timed else None
        # The LSTM runs fused (torch.lstm, the LSTMCell's own weights) over each stretch of frames in which no
        # sequence starts an episode, not one cell call per frame: the same outputs, a fraction of the kernel
        # launches and autograd nodes (a Doom DQN step 104 -> ~80 ms at 60x108, one thread).
        cuts = [0, *(k for k in range(1, steps) if bool(starts[k].any())), steps]
        outs, times = [], []
        params = [self.lstm.weight_ih, self.lstm.weight_hh, self.lstm.bias_ih, self.lstm.bias_hh]
        for a, b in zip(cuts[:-1], cuts[1:]):
            fresh = starts[a].view(batch, 1)
            h, c = h.masked_fill(fresh, 0.0), c.masked_fill(fresh, 0.0)
            out, h, c = torch.lstm(feats[a:b], (h[None], c[None]), params, True, 1, 0.0, self.training, False, False)
            h, c = h[0], c[0]
            outs.append(out)
            if self.timed:
                t = torch.where(starts[a], torch.zeros_like(t), t)
                times.append(t[None] + torch.arange(1, b - a + 1, device=t.device)[:, None])
                t = times[-1][-1]
        hs = torch.cat(outs)  # (T, B, 256)
        if not self.timed:
            return self.q(hs)
        ts = torch.cat(times)
        if int(ts.max()) > self.max_steps:
            raise ValueError(f"an episode reached step {int(ts.max())}, past the {self.max_steps} steps this net's time "
                             "embedding covers: play it on an env with the step limit it was trained with")
        y = self.head(torch.cat([hs, self.time_embedding(ts)], dim=2).flatten(0, 1))
        return PolicyValue(y.logits.view(steps, batch, -1), y.value.view(steps, batch))


class NetKind(NamedTuple):
    """Appendix C's net of one env kind: the net, its goal-embedding width, whether its recurrent goal encoder is
    the compositional one (bidirectional LSTM), whether it reads first-person frames (``frame=``, image size)."""

    net: type[nn.Module]
    width: int
    compositional: bool
    first_person: bool


#: The net of each env kind, by the kind's name as saved agents record it (``metadata["kind"]``);
#: :func:`langgoal_baselines.agent.env_kind` picks the kind from the env registry's facts.
NETS: dict[str, NetKind] = {
    "kgw-single": NetKind(KGWSingleNet, 128, compositional=False, first_person=False),
    "kgw-compose": NetKind(KGWComposeNet, 80, compositional=True, first_person=False),
    "doom": NetKind(DoomNet, 256, compositional=False, first_person=True),
}


def make_network(kind: str, encoder_name: str, table, n_actions: int, head: str = "q", frame: tuple[int, int] | None = None,
                 max_steps: int = 30, image_shape: tuple[int, ...] = (168, 300, 3)) -> nn.Module:
    """Build appendix C's net for an env kind (a key of :data:`NETS`: ``"kgw-single"``, ``"kgw-compose"``, ``"doom"``)
    with its encoder.

    ``head``: one of :data:`HEADS`. ``frame`` (first-person nets only): the size frames are shrunk to
    in the forward pass. ``max_steps``: the env's step limit (the Doom A3C head's time
    embedding). ``image_shape``: the env's frame (Doom).
    """
    from langgoal_baselines.encoders import make_encoder

    if head not in HEADS:
        raise ValueError(f"head={head!r}; choose one of {HEADS}")
    spec = NETS.get(kind) if isinstance(kind, str) else None
    if frame is not None and not (spec is not None and spec.first_person):
        raise ValueError(f"frame={frame!r} applies to the ViZDoom nets only; {kind!r} observations are used whole")
    if spec is None:
        *first, last = NETS
        raise ValueError(f"unknown network kind {kind!r}; choose {', '.join(map(repr, first))} or {last!r}")
    encoder = make_encoder(encoder_name, table, spec.width, compositional=spec.compositional)
    if spec.first_person:
        return spec.net(encoder, n_actions, height=image_shape[0], width=image_shape[1], head=head,
                        frame=None if frame is None else tuple(frame), max_steps=max_steps)
    return spec.net(encoder, n_actions, head=head)
