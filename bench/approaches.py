"""Where the fast path's training step spends its time, and the approaches measured against it.

`python bench/run.py --only approaches` (part of `make bench`). At cpu_small (GRUs of 128,
batch 64, 16 -> 60 frames), side by side in one process, each the median of repetitions:

- profile: the compiled step's wall time per part (encoders, posterior, decoder, losses,
  backward, clipping and Adam), forward parts timed on their own.
- whole_decoder_graph: the 60 decoder steps and the losses as one compiled graph instead of
  chunks of DECODE_CHUNK steps (MotionNetwork.decode_steps); its iterations/s and its compile time.
- fk_batched_matmul: the compiled losses with forward kinematics' 3x3 products as batched
  matmuls (what inductor makes of the eager code) against the broadcast sums kept in
  `Skeleton.forward_kinematics_rotmat`; forward and backward of L_rot + L_skl.
- gru_encoder_hoisted: a GRU encoder written out (input projections of all frames in one
  matmul, then compiled chunks of 10 recurrent steps) against nn.GRU; forward and backward.
- decode_chunk_lengths: the compile and the step rate for decoder chunks of 5 and of 10 steps
  (model.decode_chunk), each in a fresh process with an empty inductor cache, as a run's
  first step on a fresh machine; the wall time of 1500 steps follows from the two.

At the paper configuration (GRUs of 1024), where the utilisation target is set:

- profile_compiled_paper: the compiled step's time, the share of it spent in matmul kernels
  (torch.profiler's self time of aten::mm / addmm / bmm), the rate those kernels reach against
  the same-process 2048^2 rate, and the rates of the step's own matmul shapes (64-row products
  by the 1024 x 3072 recurrent weights and their gradients) side by side.
- gru_one_weight_gradient: a GRU layer as one autograd function whose backward forms each
  recurrent weight's gradient as one product over all time steps ((3H x T*B) by (T*B x H))
  instead of one (3H x B) by (B x H) product per step accumulated into the gradient, against
  nn.GRU; forward and backward at H = 128 and H = 1024, 60 frames.

None of the alternatives is used by the model: the whole-decoder graph compiles for minutes
and gains nothing over the chunks, batched 3 x 3 matmuls are the slower form, and the two GRU
forms gain too little (or lose) for a second GRU implementation to keep in step with nn.GRU.
They stay here so that their figures can be re-measured.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from common import summary  # bench/common.py (bench/ is on the path)
from speed import (  # bench/speed.py
    analytic_flops,
    build_model,
    first_step_seconds,
    iterations_per_second,
    matmul_flops_per_second,
    plain_step_function,
    random_batch,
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
    network = model.network
    optimizer = torch.optim.Adam(network.parameters(), lr=1e-3)
    observed, future = batch["observed"], batch["future"]
    parts: dict[str, list[float]] = {}

    def timed(name: str, function, *args):
        start = time.perf_counter()
        out = function(*args)
        parts.setdefault(name, []).append(1000 * (time.perf_counter() - start))
        return out

    for repeat in range(repeats + 2):  # two warm-ups
        h_t = timed("encoders", network.encode, network.past_encoder, observed)
        h_future = timed("encoders_future", network.encode, network.future_encoder, future)
        h_z, kl = timed("posterior", network.conditioning.posterior, h_t, h_future)
        predicted, step_kl = timed("decoder", network.decode, h_z, observed[:, -1], 60, future, 1.0)
        terms = timed("losses", network.losses, predicted, future, kl + step_kl)
        loss = terms["rot"] + terms["skl"] + 0.5 * terms["kl"]
        optimizer.zero_grad(set_to_none=True)
        timed("backward", loss.backward)
        timed("clip_and_adam", lambda: (torch.nn.utils.clip_grad_norm_(network.parameters(), 5.0), optimizer.step()))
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
    network = build_model(128, compiled=True).network
    chunk = network.decode_steps

    def decode_and_losses(h_z, last_pose, future, coins):
        _, _, poses, _ = chunk(last_pose.flatten(1), h_z, future.flatten(2), coins, None, future.shape[1])
        terms = network.sequence_losses(poses.view(future.shape), future)
        return terms["rot"].mean() + terms["skl"].mean()

    whole = torch.compile(decode_and_losses, fullgraph=True, dynamic=False)
    optimizer = torch.optim.Adam(network.parameters(), lr=1e-3)
    observed, future = batch["observed"], batch["future"]

    def step():
        h_t = network.encode(network.past_encoder, observed)
        h_z, kl = network.conditioning.posterior(h_t, network.encode(network.future_encoder, future))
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

    network = build_model(128).network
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
                lambda p, f: sum(v.mean() for v in network.sequence_losses(p, f).values()),
                fullgraph=True,
                dynamic=False,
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


MATMUL_OPS = ("aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm")


def profile_compiled_paper(repeats: int, hidden: int = 1024, batch: int = 64, steps: int = 60) -> dict:
    """Where the compiled paper-configuration step spends its time: matmul kernels or the rest."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile

    data = random_batch(batch)
    torch.manual_seed(0)
    step = plain_step_function(build_model(hidden, compiled=True))
    step(data)  # compile
    step(data)
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        step(data)
        seconds.append(time.perf_counter() - start)
    with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(2):
            step(data)
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    matmul = sum(e.self_cpu_time_total for e in events if e.key in MATMUL_OPS)
    peak = statistics.median(matmul_flops_per_second(repeats=5))
    flops = analytic_flops(hidden)
    step_seconds = statistics.median(seconds)
    matmul_seconds = matmul / total * step_seconds  # the profiled share of the unprofiled step time
    shapes = {  # the recurrent products of one step of one GRU, forward and backward
        f"{batch}x{hidden}x{3 * hidden} (h W_hh^T, forward)": (batch, hidden, 3 * hidden),
        f"{batch}x{3 * hidden}x{hidden} (dgates W_hh, backward)": (batch, 3 * hidden, hidden),
        f"{3 * hidden}x{batch}x{hidden} (W_hh's gradient, one step)": (3 * hidden, batch, hidden),
        f"{3 * hidden}x{steps * batch}x{hidden} (W_hh's gradient, {steps} steps at once)": (
            3 * hidden,
            steps * batch,
            hidden,
        ),
    }
    return {
        "hidden_size": hidden,
        "step_seconds": summary(seconds),
        "utilisation": flops / step_seconds / peak,
        "matmul_share": matmul / total,
        "matmul_rate_over_peak": flops / matmul_seconds / peak,
        "shape_rate_over_peak": {
            name: statistics.median(matmul_flops_per_second(shape=shape, repeats=10)) / peak
            for name, shape in shapes.items()
        },
        "matmul_flops_per_second": peak,
    }


class GRUOneWeightGradient(torch.autograd.Function):
    """One GRU layer over (B, T, I) from a zero state -> the last state (B, H), as nn.GRU's.

    The backward pass runs the recurrence in reverse for the states' gradients only, keeping
    each step's gate gradients, and then forms the gradients of W_hh and W_ih as one product each.
    """

    @staticmethod
    def forward(ctx, x, w_ih, w_hh, b_ih, b_hh):
        batch, steps, _ = x.shape
        projected = F.linear(x, w_ih, b_ih).transpose(0, 1)  # (T, B, 3H), all frames in one product
        h = x.new_zeros(batch, w_hh.shape[1])
        states, gates = [], []
        for t in range(steps):
            i_r, i_z, i_n = projected[t].chunk(3, -1)
            h_r, h_z, h_n = F.linear(h, w_hh, b_hh).chunk(3, -1)
            r, z = torch.sigmoid(i_r + h_r), torch.sigmoid(i_z + h_z)
            n = torch.tanh(i_n + r * h_n)
            states.append(h)
            gates.append((r, z, n, h_n))
            h = n + z * (h - n)
        ctx.save_for_backward(x, w_ih, w_hh, torch.stack(states))
        ctx.gates = gates
        return h

    @staticmethod
    def backward(ctx, grad_h):
        x, w_ih, w_hh, states = ctx.saved_tensors
        d_inputs, d_recurrent = [], []
        for t in reversed(range(x.shape[1])):
            r, z, n, h_n = ctx.gates[t]
            d_n = grad_h * (1 - z) * (1 - n * n)
            d_z = grad_h * (states[t] - n) * z * (1 - z)
            d_r = d_n * h_n * r * (1 - r)
            d_recurrent.append(torch.cat([d_r, d_z, d_n * r], -1))  # (B, 3H): d(h W_hh^T + b_hh)
            d_inputs.append(torch.cat([d_r, d_z, d_n], -1))  # (B, 3H): d(x W_ih^T + b_ih)
            grad_h = grad_h * z + d_recurrent[-1] @ w_hh
        d_recurrent_all = torch.stack(d_recurrent[::-1]).flatten(0, 1)  # (T*B, 3H), time-major
        d_inputs_all = torch.stack(d_inputs[::-1]).transpose(0, 1).flatten(0, 1)  # (B*T, 3H), as x
        grad_w_hh = d_recurrent_all.T @ states.flatten(0, 1)
        grad_w_ih = d_inputs_all.T @ x.flatten(0, 1)
        grad_x = (d_inputs_all @ w_ih).view_as(x)
        return grad_x, grad_w_ih, grad_w_hh, d_inputs_all.sum(0), d_recurrent_all.sum(0)


def gru_one_weight_gradient(repeats: int, hidden_sizes: tuple[int, ...] = (128, 1024), steps: int = 60) -> dict:
    """nn.GRU against GRUOneWeightGradient, forward and backward over `steps` frames of batch 64."""
    return {f"hidden_{hidden}": gru_forms_side_by_side(hidden, steps, repeats) for hidden in hidden_sizes}


def gru_forms_side_by_side(hidden: int, steps: int, repeats: int) -> dict:
    torch.manual_seed(0)
    gru = torch.nn.GRU(128, hidden, batch_first=True)
    x = torch.randn(64, steps, 128, requires_grad=True)
    weights = tuple(gru.parameters())  # weight_ih_l0, weight_hh_l0, bias_ih_l0, bias_hh_l0
    target = torch.randn(64, hidden)
    functions = {
        "nn_gru": lambda: gru(x)[1][-1],
        "one_weight_gradient": lambda: GRUOneWeightGradient.apply(x, *weights),
    }
    gradients: dict[str, list[torch.Tensor]] = {}
    runs = {}
    for name, function in functions.items():

        def run(function=function) -> None:
            gru.zero_grad(set_to_none=True)
            x.grad = None
            (function() * target).sum().backward()

        run()
        gradients[name] = [t.grad.clone() for t in (x, *weights) if t.grad is not None]
        runs[name] = run
    times: dict[str, list[float]] = {name: [] for name in runs}
    for repeat in range(repeats):  # interleaved, each form first in turn, so that drift affects both
        for name in list(runs)[:: 1 if repeat % 2 == 0 else -1]:
            start = time.perf_counter()
            runs[name]()
            times[name].append(1000 * (time.perf_counter() - start))
    figures: dict[str, Any] = {name: summary(values) for name, values in times.items()}
    figures["ratio_to_nn_gru"] = summary([a / b for a, b in zip(times["one_weight_gradient"], times["nn_gru"])])
    figures["max_rel_gradient_difference"] = max(
        float((a - b).abs().max() / b.abs().max()) for a, b in zip(*gradients.values(), strict=True)
    )
    return figures


def chunk_cold_start(chunk: int, iterations: int = 20, repeats: int = 3) -> dict:
    """In this process (meant to be fresh, with an empty inductor cache): the first compiled
    cpu_small step with decoder chunks of `chunk` steps, then the step rate."""
    data = random_batch(64)
    torch.manual_seed(0)
    model = build_model(128, compiled=True, decode_chunk=chunk)
    step = plain_step_function(model, p_tf=0.0)  # free-running, as most of a cpu_small run
    first = first_step_seconds(step, data)
    rates = [iterations_per_second(step, data, iterations) for _ in range(repeats)]
    return {"first_step_seconds": first, "iterations_per_second": summary(rates)}


def decode_chunk_lengths(chunks: tuple[int, ...] = (5, 10), steps: int = 1500) -> dict:
    """chunk_cold_start for each chunk length, each in a fresh process with an empty cache."""
    result: dict[str, Any] = {}
    for chunk in chunks:
        with tempfile.TemporaryDirectory(prefix="bench-chunk-") as cache:
            env = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": cache}
            command = [sys.executable, str(Path(__file__)), "--chunk-cold-start", str(chunk)]
            done = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
        figures = json.loads(done.stdout.strip().splitlines()[-1])
        rate = figures["iterations_per_second"]["median"]
        figures[f"seconds_for_{steps}_steps"] = figures["first_step_seconds"] + steps / rate
        result[f"chunk_{chunk}"] = figures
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
            "profile_compiled_paper": profile_compiled_paper(args.repeats),
            "gru_one_weight_gradient": gru_one_weight_gradient(max(args.repeats, 9)),
            "decode_chunk_lengths": decode_chunk_lengths(),
        }
    }


if __name__ == "__main__":  # python bench/approaches.py --chunk-cold-start N (decode_chunk_lengths' processes)
    if sys.argv[1:2] != ["--chunk-cold-start"] or len(sys.argv) != 3:
        sys.exit("usage: python bench/approaches.py --chunk-cold-start N")
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", torch.get_num_threads())))
    print(json.dumps(chunk_cold_start(int(sys.argv[2]))))
