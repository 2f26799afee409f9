"""Where the fast path's training step spends its time, and the approaches measured against it.

`python bench/run.py --only approaches` (part of `make bench`). At cpu_small (GRUs of 128,
batch 64, 16 -> 60 frames), side by side in one process, each the median of repetitions:

- profile: the compiled step's wall time per part (encoders, posterior, decoder, losses,
  backward, clipping and Adam), forward parts timed on their own.
- whole_decoder_graph: the 60 decoder steps and the losses as one compiled graph instead of
  chunks of DECODE_CHUNK steps (model.decode_steps); its iterations/s and its compile time.
- fk_batched_matmul: the compiled losses with forward kinematics' 3x3 products as batched
  matmuls (what inductor makes of the eager code) against the broadcast sums kept in
  `Skeleton.forward_kinematics_rotmat`; forward and backward of L_rot + L_skl.
- gru_encoder_hoisted: a GRU encoder written out (input projections of all frames in one
  matmul, then compiled chunks of 10 recurrent steps) against nn.GRU; forward and backward.

None of the three alternatives is used by the model: the first compiles for minutes and
gains nothing over the chunks, the second is the slower form, and the third gains too little
for a second GRU implementation to keep in step with nn.GRU. They stay here so that their
figures can be re-measured.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import torch
from run import (  # bench/run.py (bench/ is on the path)
    build_model,
    plain_step_function,
    random_batch,
    summary,
)
from torch.nn import functional as F


def median_ms(function, repeats: int) -> dict:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(1000 * (time.perf_counter() - start))
    return {k: round(v, 2) if isinstance(v, float) else v for k, v in summary(times).items()}


def profile(model, batch: dict, repeats: int) -> dict:
    """Milliseconds per part of one compiled training step (the forward parts timed apart)."""
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    observed, future = batch["observed"], batch["future"]
    parts: dict[str, list[float]] = {}

    def timed(name: str, function, *args):
        start = time.perf_counter()
        out = function(*args)
        parts.setdefault(name, []).append(1000 * (time.perf_counter() - start))
        return out

    for repeat in range(repeats + 2):  # two warm-ups
        h_t = timed("encoders", model.encode, model.past_encoder, observed)
        h_future = timed("encoders_future", model.encode, model.future_encoder, future)
        h_z, kl = timed("posterior", model.conditioning.posterior, h_t, h_future)
        predicted, step_kl = timed("decoder", model.decode, h_z, observed[:, -1], 60, future, 1.0)
        terms = timed("losses", model.losses, predicted, future, kl + step_kl)
        loss = terms["rot"] + terms["skl"] + 0.5 * terms["kl"]
        optimizer.zero_grad(set_to_none=True)
        timed("backward", loss.backward)
        timed("clip_and_adam", lambda: (torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0), optimizer.step()))
        if repeat < 2:
            parts.clear()
    encoders = [a + b for a, b in zip(parts.pop("encoders"), parts.pop("encoders_future"))]
    result = {
        "encoders_forward": encoders,
        **{f"{k}_forward" if k in ("posterior", "decoder", "losses") else k: v for k, v in parts.items()},
    }
    medians = {k: summary(v)["median"] for k, v in result.items()}
    total = sum(medians.values())
    return {
        "milliseconds": {k: round(v, 2) for k, v in medians.items()},
        "total_milliseconds": round(total, 2),
        "share": {k: round(v / total, 3) for k, v in medians.items()},
    }


def whole_decoder_graph(batch: dict, iterations: int, repeats: int) -> dict:
    """The 60 steps and the losses as one graph; against the chunked fast path."""
    model = build_model(128, compiled=True)
    chunk = model.decode_steps

    def decode_and_losses(h_z, last_pose, future, coins):
        _, _, poses, _ = chunk(last_pose.flatten(1), h_z, future.flatten(2), coins, None, future.shape[1])
        terms = model.sequence_losses(poses.view(future.shape), future)
        return terms["rot"].mean() + terms["skl"].mean()

    whole = torch.compile(decode_and_losses, fullgraph=True, dynamic=False)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    observed, future = batch["observed"], batch["future"]

    def step():
        h_t = model.encode(model.past_encoder, observed)
        h_z, kl = model.conditioning.posterior(h_t, model.encode(model.future_encoder, future))
        coins = torch.rand(future.shape[1], future.shape[0], 1) < 0.5
        loss = whole(h_z, observed[:, -1], future, coins) + 0.5 * kl.mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    start = time.perf_counter()
    step()
    compile_seconds = time.perf_counter() - start
    chunked = plain_step_function(build_model(128, compiled=True), p_tf=0.5)
    chunked(batch)
    rates: list[float] = []
    chunked_rates: list[float] = []
    for _ in range(repeats):
        for function, out in ((step, rates), (lambda: chunked(batch), chunked_rates)):
            start = time.perf_counter()
            for _ in range(iterations):
                function()
            out.append(iterations / (time.perf_counter() - start))
    return {
        "first_step_seconds": compile_seconds,
        "iterations_per_second": summary(rates),
        "iterations_per_second_chunked": summary(chunked_rates),
        "ratio_to_chunked": summary([a / b for a, b in zip(rates, chunked_rates)]),
    }


def fk_batched_matmul(repeats: int) -> dict:
    """Compiled L_rot + L_skl, forward and backward, with FK's products as matmuls and as broadcast sums."""
    import stochmotion.skeleton as skeleton_module

    model = build_model(128)
    generator = torch.Generator().manual_seed(0)
    from stochmotion.geometry import quat_normalize

    predicted = quat_normalize(torch.randn(64, 60, 32, 4, generator=generator)).requires_grad_()
    future = quat_normalize(torch.randn(64, 60, 32, 4, generator=generator))
    result = {}
    kept = (skeleton_module._vecmat_sum, skeleton_module._matmat_sum)
    products: tuple[Callable[..., torch.Tensor], Callable[..., torch.Tensor]]
    for name, products in (("broadcast_sums", kept), ("batched_matmul", (torch.matmul, torch.matmul))):
        skeleton_module._vecmat_sum, skeleton_module._matmat_sum = products
        try:
            losses = torch.compile(
                lambda p, f: sum(v.mean() for v in model.sequence_losses(p, f).values()), fullgraph=True, dynamic=False
            )
            torch._dynamo.reset()

            def run(losses=losses):
                predicted.grad = None
                losses(predicted, future).backward()

            run()
            result[name] = median_ms(run, repeats)
        finally:
            skeleton_module._vecmat_sum, skeleton_module._matmat_sum = kept
    torch._dynamo.reset()
    result["ratio_matmul_to_sums"] = result["batched_matmul"]["median"] / result["broadcast_sums"]["median"]
    return result


def gru_encoder_hoisted(repeats: int, chunk: int = 10) -> dict:
    """nn.GRU over 60 frames against a written-out GRU (hoisted input projections, compiled chunks)."""
    torch.manual_seed(0)
    gru = torch.nn.GRU(128, 128, batch_first=True)
    x = torch.randn(64, 60, 128)

    def steps(projected, h, w_hh, b_hh):
        for k in range(projected.shape[1]):
            i_r, i_z, i_n = projected[:, k].chunk(3, -1)
            h_r, h_z, h_n = F.linear(h, w_hh, b_hh).chunk(3, -1)
            r, z = torch.sigmoid(i_r + h_r), torch.sigmoid(i_z + h_z)
            h = (1 - z) * torch.tanh(i_n + r * h_n) + z * h
        return h

    compiled = torch.compile(steps, fullgraph=True, dynamic=False)

    def written_out():
        projected = F.linear(x, gru.weight_ih_l0, gru.bias_ih_l0)  # all frames in one matmul
        h = x.new_zeros(64, 128)
        for start in range(0, 60, chunk):
            h = compiled(projected[:, start : start + chunk], h, gru.weight_hh_l0, gru.bias_hh_l0)
        return h

    def native():
        return gru(x)[1][-1]

    difference = float((written_out() - native()).abs().max())
    result: dict[str, Any] = {}
    for name, function in (("nn_gru", native), ("written_out_compiled", written_out)):

        def run(function=function):
            gru.zero_grad(set_to_none=True)
            function().square().sum().backward()

        run()
        result[name] = median_ms(run, repeats)
    result["max_abs_difference"] = difference
    result["ratio_written_out_to_nn_gru"] = result["written_out_compiled"]["median"] / result["nn_gru"]["median"]
    return result


def bench_approaches(args) -> dict:
    batch = random_batch(64)
    repeats = max(args.repeats, 5)
    torch.manual_seed(0)
    model = build_model(128, compiled=True)
    plain_step_function(model)(batch)  # compile its graphs
    return {
        "approaches": {
            "profile_compiled_cpu_small": profile(model, batch, repeats),
            "whole_decoder_graph": whole_decoder_graph(batch, args.small_iterations, args.repeats),
            "fk_batched_matmul": fk_batched_matmul(repeats),
            "gru_encoder_hoisted": gru_encoder_hoisted(repeats),
        }
    }
