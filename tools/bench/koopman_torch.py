#!/usr/bin/env python3
"""The PyTorch side of `koop bench koopman`: the same Koopman LQR cases, written from the paper's equations
(Yin, Welle, Kragic, IROS 2022, Eq. 14-20, with the consistent Riccati forms of docs/design.md §6).

float32, one thread. Prints `case NAME MICROSECONDS` lines on stdout (after one `blas TEXT` line) for the C++ side
to parse, and the BLAS in use on stderr. Run it alone with `python3 tools/bench/koopman_torch.py [--filter RE]`;
`koop bench koopman --torch` runs it with --serve and asks for one case at a time.
"""

import argparse
import ctypes
import os
import re
import statistics
import sys
import time

# One thread everywhere, set before torch (and its BLAS) loads.
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"

import torch  # noqa: E402

X_DIM, U_DIM = 8, 2


def mlp(widths):
    """Linear layers with tanh between them and none after the last."""
    layers = []
    for i in range(len(widths) - 1):
        layers.append(torch.nn.Linear(widths[i], widths[i + 1]))
        if i + 2 < len(widths):
            layers.append(torch.nn.Tanh())
    return torch.nn.Sequential(*layers)


class KoopmanLqr(torch.nn.Module):
    """phi: R^n -> R^k; phi(x') ~ A phi(x) + B u; u = -K0 phi(x) + k0 from the T-step LQR in latent space."""

    def __init__(self, k, horizon, hidden):
        super().__init__()
        self.k, self.horizon = k, horizon
        self.phi = mlp([X_DIM, *hidden, k])
        self.decoder = mlp([k, *hidden, X_DIM])
        self.a = torch.nn.Parameter(torch.randn(k, k) / k**0.5)
        self.b = torch.nn.Parameter(torch.randn(k, U_DIM) / k**0.5)
        self.log_q = torch.nn.Parameter(torch.zeros(k))
        self.goal = torch.nn.Parameter(torch.zeros(k, 1))
        self.register_buffer("log_r", torch.zeros(U_DIM))  # R is frozen, as in the paper

    def network_params(self):
        return list(self.phi.parameters()) + list(self.decoder.parameters())

    def koopman_params(self):
        return [self.a, self.b, self.log_q, self.goal]

    def riccati(self):
        """Backward recursion from S_T = Q, s_T = Q g to the first-step gains K0 (m x k) and k0 (m x 1)."""
        a, b, k = self.a, self.b, self.k
        q = torch.diag(torch.exp(self.log_q))
        r = torch.diag(torch.exp(self.log_r))
        qg = q @ self.goal
        s_mat, s_vec = q, qg
        for _ in range(self.horizon):
            bt_s = b.t() @ s_mat
            m = bt_s @ b + r
            gains = torch.linalg.solve(m, torch.cat([bt_s @ a, b.t() @ s_vec], dim=1))
            gain, feedforward = gains[:, :k], gains[:, k:]
            closed = a - b @ gain
            s_mat = a.t() @ s_mat @ closed + q
            s_mat = 0.5 * (s_mat + s_mat.t())
            s_vec = closed.t() @ s_vec + qg
        return gain, feedforward

    def forward(self, x):
        """phi(x) and the policy output u (N x m)."""
        z = self.phi(x)
        gain, feedforward = self.riccati()
        return z, feedforward.t() - z @ gain.t()


def mean_sq_norm(d):
    return d.square().sum() / d.shape[0]


def measure(fn, min_time):
    """Median over repeated chunks of the mean time of one call, in microseconds."""
    for _ in range(3):
        fn()
    # Size a chunk to about 1/20 of the budget so the median sees enough chunks.
    n, elapsed = 1, 0.0
    while True:
        start = time.perf_counter()
        for _ in range(n):
            fn()
        elapsed = time.perf_counter() - start
        if elapsed >= min_time / 20 or n >= 1 << 20:
            break
        n *= 2
    chunks = []
    deadline = time.perf_counter() + min_time
    while len(chunks) < 5 or (time.perf_counter() < deadline and len(chunks) < 200):
        start = time.perf_counter()
        for _ in range(n):
            fn()
        chunks.append((time.perf_counter() - start) / n)
    return statistics.median(chunks) * 1e6


def forward_case(k, horizon, hidden, batch):
    model = KoopmanLqr(k, horizon, hidden)
    x = torch.randn(batch, X_DIM)

    def run():
        model(x)

    return run


def grid_case(k, horizon, backward):
    """The Riccati grid's dense cases: the policy forward for one state and, with backward, mean(u^2).backward()."""
    model = KoopmanLqr(k, horizon, [32, 32])
    x = torch.randn(1, X_DIM)

    def run():
        _, u = model(x)
        if backward:
            u.square().mean().backward()

    return run


def act_case(hidden):
    model = KoopmanLqr(4, 5, hidden)
    with torch.no_grad():
        gain, feedforward = model.riccati()
    x = torch.randn(1, X_DIM)

    def run():
        with torch.no_grad():
            z = model.phi(x)
            return feedforward.t() - z @ gain.t()

    return run


def train_case(batch):
    model = KoopmanLqr(4, 5, [64, 64])
    opt = torch.optim.Adam([{"params": model.network_params(), "lr": 2.5e-4},
                            {"params": model.koopman_params(), "lr": 1e-2}])
    x, u, x_next = torch.randn(batch, X_DIM), torch.randn(batch, U_DIM), torch.randn(batch, X_DIM)

    def run():
        opt.zero_grad()
        z, policy_u = model(x)
        fit = mean_sq_norm(model.phi(x_next) - z @ model.a.t() - u @ model.b.t())
        recons = mean_sq_norm(model.decoder(z) - x)
        loss = policy_u.square().mean() + fit + recons
        loss.backward()
        opt.step()

    return run


def cases():
    """(name, factory) in the order the C++ side lists them; names match koopman_bench.cpp."""
    out = []
    for k in (4, 16, 64):
        for horizon in (5, 20, 50):
            out.append((f"forward_k{k}_T{horizon}_h32_b1", lambda k=k, h=horizon: forward_case(k, h, [32, 32], 1)))
    for batch in (1, 1000):
        out.append((f"forward_k4_T5_h256_b{batch}", lambda b=batch: forward_case(4, 5, [256, 256], b)))
    for hidden in (32, 256):
        out.append((f"act_h{hidden}", lambda h=hidden: act_case([h, h])))
    for batch in (64, 4096):
        out.append((f"train_b{batch}", lambda b=batch: train_case(b)))
    for k in (16, 32, 64, 128, 256):
        for horizon in (5, 20, 50):
            for backward in (False, True):
                name = f"dense_k{k}_T{horizon}_{'fwdbwd' if backward else 'fwd'}"
                out.append((name, lambda k=k, h=horizon, b=backward: grid_case(k, h, b)))
    return out


def blas_description():
    """Which BLAS library this process loaded, e.g. 'OpenBLAS 0.3.21 ... (openblas-pthread, 1 thread)'."""
    a = torch.randn(64, 64)
    a @ a  # make sure the BLAS is loaded and used
    paths = set()
    with open("/proc/self/maps") as maps:
        for line in maps:
            path = line.split()[-1]
            if re.search(r"blas|mkl", os.path.basename(path)):
                paths.add(os.path.realpath(path))
    for path in sorted(paths):
        if "openblas" in os.path.basename(path):
            lib = ctypes.CDLL(path)
            lib.openblas_get_config.restype = ctypes.c_char_p
            config = lib.openblas_get_config().decode().strip()
            threads = lib.openblas_get_num_threads()
            plural = "s" if threads != 1 else ""
            return f"{config} ({os.path.basename(os.path.dirname(path))}, {threads} thread{plural})"
    if paths:
        return ", ".join(sorted(os.path.basename(p) for p in paths))
    return "none found (" + " ".join(l.strip() for l in torch.__config__.show().splitlines() if "BLAS" in l) + ")"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--filter", default="", help="regular expression on case names")
    parser.add_argument("--min-time", type=float, default=0.3, help="seconds spent on each case at least")
    parser.add_argument("--serve", action="store_true",
                        help="read case names on stdin, one a line, and answer each with its `case` line")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    blas = blas_description()
    if not args.serve:  # served, the C++ side prints it in its table header
        print(f"torch {torch.__version__}, BLAS: {blas}", file=sys.stderr)
    print(f"blas torch {torch.__version__}, {blas}", flush=True)
    factories = dict(cases())
    if args.serve:
        for line in sys.stdin:
            name = line.strip()
            if name in factories:
                print(f"case {name} {measure(factories[name](), args.min_time):.4f}", flush=True)
            else:
                print(f"unknown {name}", flush=True)
        return
    pattern = re.compile(args.filter)
    for name, factory in cases():
        if pattern.search(name):
            print(f"case {name} {measure(factory(), args.min_time):.4f}", flush=True)


if __name__ == "__main__":
    main()
