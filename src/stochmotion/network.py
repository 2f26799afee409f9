"""The shared network (SPEC 3.1): one `nn.Module` for every conditioning scheme.

    observed (B, t, J, 4) --past_encoder GRU--> h_t (B, L)
    future   (B, T, J, 4) --future_encoder GRU--> h_T (B, L)          (training only)
    conditioning(h_t, h_T) --> h_z (B, L), KL (B,)                    (SPEC 3.2)
    decoder GRU cell from h_z, autoregressive from the last observed pose:
        x_{k+1} = normalise(x_k + head(h_k)) per joint                 (residual quaternions)
        joints constant in the training data keep their constant rotation, and
        quaternion components that are zero there stay exactly zero   (SPEC 3.1)

Losses per sequence: L_rot, the sign-aware squared quaternion error over the joints that
are predicted (the constant joints are not), and L_skl, the squared error of
forward-kinematics positions (metres) after global alignment (root rotation and
translation zeroed); both summed over frames and joints (and x, y, z), like a Gaussian
log-likelihood. The KL is summed over latent dimensions (and over steps for per-step
schemes). The reconstruction is rot_weight * L_rot + skl_weight * L_skl.

Everything here computes; training (schedules, optimiser, logging, checkpoints) is the
LightningModule around it, `stochmotion.model.Backbone`, and evaluation uses this module
as it is. The network never looks at which scheme it holds: it calls the
`stochmotion.conditioning.Conditioning` hooks, and the scheme is built from its config's
`_target_` (`conf/conditioning/*.yaml`).

The exact fast path (`compile`): the decoder steps, the losses and the sampled futures'
forward kinematics run through torch.compile (`fast`). Every random draw is taken outside
the compiled graphs, so they give the eager results up to floating-point reassociation.
"""

from collections.abc import Callable, Mapping

import hydra
import torch
from torch import Tensor, nn

from stochmotion.conditioning import Conditioning, weight_norm
from stochmotion.data.constants import ConstantRotations
from stochmotion.geometry import quat_normalize, quat_sign_aware_sq_error
from stochmotion.methods import strip_report
from stochmotion.skeleton import skeleton_for

DECODE_CHUNK = 10  # the default of `decode_chunk`: decoder steps per compiled call (`MotionNetwork.decode`)
RECOMPILE_LIMIT = 64  # graphs per compiled method (`MotionNetwork.fast`)


class Samples:
    """K futures per condition: `quaternions` (B, K, T, J, 4), local unit quaternions, and
    `positions` (B, K, T, J, 3), their forward kinematics in metres with the root at the origin,
    computed when first read (the evaluations that convert the quaternions themselves never pay
    for it)."""

    def __init__(self, quaternions: Tensor, kinematics: Callable[[Tensor], Tensor]):
        self.quaternions = quaternions
        self._kinematics = kinematics
        self._positions: Tensor | None = None

    @property
    def positions(self) -> Tensor:
        if self._positions is None:
            self._positions = self._kinematics(self.quaternions)
        return self._positions


class MotionNetwork(nn.Module):
    """Past/future GRU encoders, a conditioning scheme and a GRU-cell decoder (SPEC 3.1).

    Args:
        conditioning: the scheme's config, `_target_` plus its own options (a `report:`
            block is ignored); hidden_size and pose_size are filled in here.
        skeleton: dataset name for `skeleton_for` ("synthetic", "h36m", "cmu").
        n_predicted: default horizon T of `sample`.
        hidden_size: L, of both encoders, the decoder and h_z.
        rot_weight, skl_weight: weights of L_rot and L_skl in the reconstruction (1 and 1 in the paper).
        constants: `ConstantRotations.to_dict()` of the training data; None holds nothing.
        hold_constant: whether the decoder holds those rotations (SPEC 3.1); false predicts
            every joint freely (an ablation).
        compile: the exact fast path (see the module docstring; `fast`).
        decode_chunk: decoder steps per compiled graph (`decode`). Longer graphs make fewer
            calls and take longer to compile; the results do not depend on it.
    """

    # Buffers (register_buffer), derived from the options.
    held_joints: Tensor  # (J,) bool
    held_quaternions: Tensor  # (J, 4)
    free_components: Tensor  # (J, 4)

    def __init__(
        self,
        conditioning: Mapping,
        skeleton: str = "h36m",
        n_predicted: int = 60,
        hidden_size: int = 128,
        rot_weight: float = 1.0,
        skl_weight: float = 1.0,
        constants: Mapping | None = None,
        hold_constant: bool = True,
        compile: bool = False,
        decode_chunk: int = DECODE_CHUNK,
    ):
        if decode_chunk < 1:
            raise ValueError(f"model.decode_chunk={decode_chunk}; expected a number of decoder steps, at least 1")
        super().__init__()
        self.skeleton = skeleton_for(skeleton)
        self.n_joints = self.skeleton.n_joints
        self.pose_size = pose = 4 * self.n_joints  # P
        self.n_predicted = n_predicted
        self.hidden_size = hidden_size
        self.rot_weight, self.skl_weight = rot_weight, skl_weight
        self.use_compile, self.decode_chunk = compile, decode_chunk
        self.compile_mode: str | None = None  # torch.compile's mode, e.g. "reduce-overhead" (CUDA graphs)
        self.constants = ConstantRotations.from_dict(dict(constants)) if constants else None
        if self.constants is not None and self.constants.n_joints != self.n_joints:
            raise ValueError(
                f"model.constants describe {self.constants.n_joints} joints; "
                f"the {skeleton} skeleton has {self.n_joints}"
            )
        held = self.constants if (self.constants is not None and hold_constant) else ConstantRotations(self.n_joints)
        # Derived from the options, so not saved in the state dict (older checkpoints lack them).
        self.register_buffer("held_joints", held.joint_mask(), persistent=False)  # (J,)
        self.register_buffer("held_quaternions", held.quaternion_table(), persistent=False)  # (J, 4)
        self.register_buffer("free_components", held.component_mask(), persistent=False)  # (J, 4)

        # The order of the modules is the order of the parameters, which optimizer states follow.
        self.past_encoder = nn.GRU(pose, hidden_size, batch_first=True)
        self.future_encoder = nn.GRU(pose, hidden_size, batch_first=True)
        # The `report:` block says how reports show the scheme (stochmotion.methods), not how to build it.
        self.conditioning: Conditioning = hydra.utils.instantiate(
            strip_report(conditioning), hidden_size=hidden_size, pose_size=pose
        )
        if not self.conditioning.encodes_future:
            # Neither run nor trained (DDP needs every trained parameter in every step); kept so
            # that every scheme's checkpoints have one layout.
            self.future_encoder.requires_grad_(False)
        self.decoder = nn.GRUCell(pose + self.conditioning.step_input_size, hidden_size)
        self.pose_head = nn.Linear(hidden_size, pose)  # residual on the previous pose
        # Zero residual at initialisation: training starts from the zero-velocity baseline.
        nn.init.zeros_(self.pose_head.weight)
        nn.init.zeros_(self.pose_head.bias)

    # ------------------------------------------------------------------ pieces
    def hold(self, poses: Tensor) -> Tensor:
        """Unnormalised poses (..., J, 4) -> unit quaternions with the constant rotations held (SPEC 3.1)."""
        poses = quat_normalize(poses * self.free_components)
        return torch.where(self.held_joints[:, None], self.held_quaternions, poses)

    def encode(self, encoder: nn.GRU, poses: Tensor) -> Tensor:
        """(B, F, J, 4) -> final hidden state (B, L)."""
        assert poses.shape[-2:] == (self.n_joints, 4), poses.shape
        _, h = encoder(poses.flatten(2))  # h: (1, B, L)
        return h[-1]

    def decode(
        self,
        h_z: Tensor,
        last_pose: Tensor,
        steps: int,
        future: Tensor | None = None,
        p_tf: float = 0.0,
    ) -> tuple[Tensor, Tensor]:
        """Autoregressive decoding from h_z (N, L) and the last observed pose (N, J, 4).

        future (N, T, J, 4): the ground truth, for teacher forcing with
        probability p_tf per step and sequence, and for per-step posteriors;
        None when sampling. Returns poses (N, T, J, 4) and the per-step KL (N,).

        Every random draw of the decoding is taken here, before the first step: the
        teacher-forcing coins and the scheme's per-step noise (`Conditioning.step_noise`).
        The steps themselves draw nothing, so the compiled decoder (`compile`) takes
        exactly the eager decoder's draws. They run `decode_chunk` at a time, the compiled
        function being one graph of that many steps; a last, shorter chunk runs eagerly.
        """
        n = h_z.shape[0]
        coins = None  # (T, N, 1): feed the truth at the next step; drawn only while p_tf > 0
        if future is not None and p_tf > 0.0:
            coins = torch.rand(steps, n, 1, device=h_z.device) < p_tf
        elif future is not None and torch.is_grad_enabled():  # training after teacher forcing: the
            coins = h_z.new_zeros(steps, n, 1, dtype=torch.bool)  # same graph, no draw
        noise = self.conditioning.step_noise(steps, n, h_z)  # (T, N, D) or None
        targets = future.flatten(2) if future is not None else None  # (N, T, P)
        # Contiguous inputs: a compiled graph is specialised on its inputs' strides, and these
        # would otherwise carry the window's length (t + T) into it.
        x, h = last_pose.flatten(1).contiguous(), h_z  # (N, P), (N, L)
        if self.use_compile and h.requires_grad and not x.requires_grad:
            # Every later chunk's x, the previous chunk's last pose, requires grad; a graph is
            # specialised on that, and the first chunk would otherwise compile a second one.
            x = x.detach().requires_grad_()
        kl = h_z.new_zeros(n)
        poses = []
        length = self.decode_chunk
        for start in range(0, steps, length):
            stop = min(start + length, steps)
            run = self.fast("decode_steps") if stop - start == length else self.decode_steps
            x, h, chunk, chunk_kl = run(
                x,
                h,
                None if targets is None else targets[:, start:stop].contiguous(),
                None if coins is None else coins[start:stop],
                None if noise is None else noise[start:stop],
                stop - start,
            )
            poses.append(chunk)
            kl = kl + chunk_kl
        return torch.cat(poses, dim=1).view(n, steps, self.n_joints, 4), kl

    def decode_steps(
        self,
        x: Tensor,
        h: Tensor,
        targets: Tensor | None,
        coins: Tensor | None,
        noise: Tensor | None,
        steps: int,
    ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """`steps` decoder steps, deterministic given their draws (see `decode`).

        x (N, P) the previous pose, h (N, L) the state; targets (N, steps, P) the truth or
        None; coins (steps, N, 1) teacher forcing or None; noise (steps, N, D) or None.
        Returns the last input pose, the state, the poses (N, steps, P) and the KL (N,).
        """
        n = h.shape[0]
        kl = h.new_zeros(n)
        poses = []
        for k in range(steps):
            target = targets[:, k] if targets is not None else None  # (N, P)
            if self.conditioning.step_input_size:
                assert noise is not None, "a scheme with a step input draws its step noise (decode)"
                extra, step_kl = self.conditioning.step_input(x, target, noise[k])  # (N, D), (N,)
                x_in, kl = torch.cat([x, extra], dim=-1), kl + step_kl
            else:
                x_in = x
            h = self.decoder(x_in, h)  # (N, L)
            pose = self.hold((x + self.pose_head(h)).view(n, self.n_joints, 4)).flatten(1)
            poses.append(pose)
            if coins is None:
                x = pose
            else:
                assert target is not None, "teacher-forcing coins come with the targets (decode)"
                x = torch.where(coins[k], target, pose)
        return x, h, torch.stack(poses, dim=1), kl

    # ---------------------------------------------------------------- compiled path
    def fast(self, name: str):
        """The method `name`, compiled with torch.compile when `compile` is on (else as it is).

        Compiled once per network and method; the graphs are deterministic functions of their
        inputs (no random draws inside), so the compiled path gives the eager path's results
        up to floating-point reassociation (tests/model/test_compiled.py).
        """
        method = getattr(self, name)
        if not self.use_compile:
            return method
        compiled = self.__dict__.setdefault("_compiled", {})
        if name not in compiled:
            # One graph per batch size, hidden size, skeleton, scheme, grad mode and autocast state,
            # all of one code object: a process that trains, validates and samples several models
            # (the benchmark, training curves) needs more than dynamo's default of 8.
            torch._dynamo.config.recompile_limit = max(torch._dynamo.config.recompile_limit, RECOMPILE_LIMIT)
            # dynamic=False: a new size (validation's batch after training's, the K futures of
            # sampling) gets a static graph of its own, never a slower dynamic-shape graph.
            compiled[name] = torch.compile(method, fullgraph=True, dynamic=False, mode=self.compile_mode)
        return compiled[name]

    def __getstate__(self) -> dict:
        # Compiled functions are bound to this instance: a copy compiles its own.
        return {k: v for k, v in self.__dict__.items() if k != "_compiled"}

    # ---------------------------------------------------------------- reconstruction
    def forward(self, observed: Tensor, future: Tensor, p_tf: float = 0.0) -> tuple[Tensor, Tensor]:
        """Posterior reconstruction: (B, t, J, 4), (B, T, J, 4) -> predicted (B, T, J, 4), KL (B,)."""
        assert observed.shape[0] == future.shape[0], (observed.shape, future.shape)
        h_t = self.encode(self.past_encoder, observed)  # (B, L)
        h_future = self.encode(self.future_encoder, future) if self.conditioning.encodes_future else None  # (B, L)
        h_z, kl = self.conditioning.posterior(h_t, h_future)
        assert h_z.shape == h_t.shape and kl.shape == h_t.shape[:1], (h_z.shape, kl.shape)
        predicted, step_kl = self.decode(h_z, observed[:, -1], future.shape[1], future, p_tf)
        return predicted, kl + step_kl

    def sequence_losses(self, predicted: Tensor, future: Tensor) -> dict[str, Tensor]:
        """L_rot and L_skl of every sequence: (B, T, J, 4), (B, T, J, 4) -> {"rot": (B,), "skl": (B,)}."""
        rot = quat_sign_aware_sq_error(predicted, future).masked_fill(self.held_joints, 0.0).sum((1, 2))
        positions = self.skeleton.forward_kinematics(self.skeleton.align_globally(predicted))
        with torch.no_grad():
            truth = self.skeleton.forward_kinematics(self.skeleton.align_globally(future))
        skl = (positions - truth).square().sum((1, 2, 3))
        return {"rot": rot, "skl": skl}

    def losses(self, predicted: Tensor, future: Tensor, kl: Tensor) -> dict[str, Tensor]:
        """L_rot, L_skl and KL, each averaged over the batch (see the module docstring)."""
        terms = self.fast("sequence_losses")(predicted, future)
        return {"rot": terms["rot"].mean(), "skl": terms["skl"].mean(), "kl": kl.mean()}

    def reconstruction(self, terms: dict[str, Tensor]) -> Tensor:
        """rot_weight * L_rot + skl_weight * L_skl, of `losses` (0-d) or `sequence_losses` (B,)."""
        return self.rot_weight * terms["rot"] + self.skl_weight * terms["skl"]

    def elbo_terms(self, observed: Tensor, future: Tensor) -> tuple[Tensor, Tensor]:
        """The ELBO's terms per sequence (SPEC 5), fully autoregressive (p_tf = 0):
        (B, t, J, 4), (B, T, J, 4) -> reconstruction (B,), KL (B,)."""
        predicted, kl = self(observed, future, p_tf=0.0)
        return self.reconstruction(self.sequence_losses(predicted, future)), kl

    # ---------------------------------------------------------------- sampling
    @torch.no_grad()
    def initial_states(self, observed: Tensor, k: int, **prior_options) -> Tensor:
        """Decoder initial states h_z of K prior samples: (B, t, J, 4) -> (B, K, L).

        prior_options go to the scheme's `prior` (e.g. Mix-and-Match's
        share_indices / share_noise).
        """
        h_z = self.conditioning.prior(self.encode(self.past_encoder, observed), k, **prior_options)
        assert h_z.shape == (observed.shape[0], k, self.hidden_size), h_z.shape
        return h_z

    @torch.no_grad()
    def sample(self, observed: Tensor, k: int, steps: int | None = None, **prior_options) -> Samples:
        """K futures per condition, vectorised over K: (B, t, J, 4) -> Samples (B, K, T, J, 4|3)."""
        b, steps = observed.shape[0], steps or self.n_predicted
        h_z = self.initial_states(observed, k, **prior_options).flatten(0, 1)  # (B K, L)
        last = observed[:, -1:].expand(b, k, self.n_joints, 4).flatten(0, 1)  # (B K, J, 4)
        poses, _ = self.decode(h_z, last, steps)  # (B K, T, J, 4)
        quaternions = poses.view(b, k, steps, self.n_joints, 4)
        return Samples(quaternions, self.fast("positions"))

    def positions(self, quaternions: Tensor) -> Tensor:
        """Forward kinematics of local quaternions: (..., J, 4) -> (..., J, 3), root at the origin."""
        return self.skeleton.forward_kinematics(quaternions)

    # ---------------------------------------------------------------- capacity
    def noise_weight_norms(self) -> dict[str, float]:
        """Norms of the weights acting on z and on the condition, and their ratio (SPEC 5).

        From the scheme for noise that enters h_z; for noise that enters the
        decoder at every step, from the decoder's input columns (z_k against
        the previous pose).
        """
        norms = dict(self.conditioning.noise_weight_norms())
        if self.conditioning.step_input_size:
            weight = self.decoder.weight_ih  # (3L, P + D)
            norms.update(
                noise=weight_norm(weight[:, self.pose_size :]),
                condition=weight_norm(weight[:, : self.pose_size]),
            )
        norms["ratio"] = norms["noise"] / max(norms["condition"], 1e-12)
        return norms

    def parameter_counts(self) -> dict[str, int]:
        """{"sampling": the parameters that sampling uses, "total": all} (Table 1's capacity column).

        Sampling runs the past encoder, the scheme's prior path, the decoder cell and the pose
        head; the future encoder and the scheme's posterior-only modules (`posterior_modules`)
        serve training and the ELBO only.
        """
        unused = {id(p) for m in (self.future_encoder, *self.conditioning.posterior_modules()) for p in m.parameters()}
        every = list(self.parameters())
        return {
            "sampling": sum(p.numel() for p in every if id(p) not in unused),
            "total": sum(p.numel() for p in every),
        }
