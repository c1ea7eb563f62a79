"""Write shipekf/filters/batch_step.py: the paper EKF's covariance arithmetic with every loop unrolled.

    python scripts/gen_ekf_step.py            # rewrite the module
    python scripts/gen_ekf_step.py --check    # exit 1 if the module is not what this script writes

The loops are those of shipekf.filters.batch_kernel's docstring (the prediction's
P + DP + (DP)^T + D P D^T + Q dt, the update through the Cholesky factor of S, the NEES
through that of P), unrolled into straight-line code on local numbers, with the operations
in the same order as the loops, so that the results are those of the loops bit for bit for a
symmetric P (the unrolled code reads the upper triangle only; the filter keeps P exactly
symmetric: its start is diagonal and every step mirrors what it writes).
Unrolled, the compiler keeps the matrix in registers instead of re-reading memory that might
have changed, and a filter-step costs about two thirds of the loops' (make bench).
tests/test_batch.py runs ``--check``.
"""
from __future__ import annotations

import sys
from pathlib import Path

TARGET = Path(__file__).resolve().parents[1] / "shipekf" / "filters" / "batch_step.py"
N = 6
D_COLS = (0, 1, 3, 4, 5)      # column 2 of D = dt J is zero


def p(i: int, j: int) -> str:
    """The local holding P[i, j] of a symmetric P (upper triangle)."""
    return f"p{min(i, j)}{max(i, j)}"


def _load_upper(lines, indent="    "):
    for i in range(N):
        lines.append(indent + "; ".join(f"p{i}{j} = P[{i}, {j}]" for j in range(i, N)))


def propagate() -> list[str]:
    args = ", ".join(f"d{i}{k}" for i in range(3) for k in D_COLS)
    out = ["@njit(error_model=\"numpy\", inline=\"always\")",
           f"def propagate(P, {args}, q, dt):",
           '    """In place on the symmetric (6, 6) ``P``: P + DP + (DP)^T + D P D^T + diag(q) dt, with',
           '    ``dIK`` = D[I, K] of D = dt J (3, 6; column 2 zero)."""']
    _load_upper(out)
    for i in range(3):
        for j in range(N):
            out.append(f"    dp{i}{j} = " + " + ".join(f"d{i}{k} * {p(k, j)}" for k in D_COLS))
    for i in range(N):
        for j in range(i, N):
            e = p(i, j)
            if i < 3:
                e += f" + dp{i}{j}"
                if j < 3:
                    e += f" + (dp{j}{i} + (" + " + ".join(f"dp{i}{k} * d{j}{k}" for k in D_COLS) + "))"
            elif j < 3:
                e += f" + dp{j}{i}"
            if i == j:
                e = f"({e}) + q[{i}] * dt"
            out.append(f"    v = {e}")
            out.append(f"    P[{i}, {j}] = v" + (f"; P[{j}, {i}] = v" if i != j else ""))
    return out


def update(m: int) -> list[str]:
    ys = ", ".join(f"y{i}" for i in range(m))
    rs = ", ".join(f"r{i}" for i in range(m))
    out = ["@njit(error_model=\"numpy\", inline=\"always\")",
           f"def update{m}(x, P, {ys}, {rs}, S, v):",
           f'    """One update with H = [I_{m} 0]: innovation ``y`` and variances ``r`` (R diagonal), in place on',
           f'    ``x`` (6,) and ``P`` (6, 6); ``S`` ({m}, {m}) receives the innovation covariance, ``v`` ({m},)',
           '    the whitened innovation L^-1 y (S = L L^T)."""']
    _load_upper(out)
    for i in range(m):
        for j in range(m):
            s = p(i, j) + (f" + r{i}" if i == j else "")
            out.append(f"    s{i}{j} = {s}")
            out.append(f"    S[{i}, {j}] = s{i}{j}")
    for j in range(m):                          # Cholesky, as batch_kernel._cholesky
        d = f"s{j}{j}" + "".join(f" - l{j}{k} * l{j}{k}" for k in range(j))
        out.append(f"    l{j}{j} = math.sqrt({d})")
        for i in range(j + 1, m):
            s = f"s{i}{j}" + "".join(f" - l{i}{k} * l{j}{k}" for k in range(j))
            out.append(f"    l{i}{j} = ({s}) / l{j}{j}")
    for j in range(m):                          # W^T = L^-1 G^T, v = L^-1 y
        out.append(f"    inv = 1.0 / l{j}{j}")
        for c in range(N):
            s = p(j, c) + "".join(f" - l{j}{k} * w{k}{c}" for k in range(j))
            out.append(f"    w{j}{c} = ({s}) * inv")
        s = f"y{j}" + "".join(f" - l{j}{k} * v{k}" for k in range(j))
        out.append(f"    v{j} = ({s}) * inv")
        out.append(f"    v[{j}] = v{j}")
    for a in range(N):
        out.append(f"    x[{a}] += 0.0 + " + " + ".join(f"w{j}{a} * v{j}" for j in range(m)))
    for a in range(N):
        for c in range(a, N):
            out.append(f"    t = {p(a, c)} - (0.0 + " + " + ".join(f"w{j}{a} * w{j}{c}" for j in range(m)) + ")")
            out.append(f"    P[{a}, {c}] = t" + (f"; P[{c}, {a}] = t" if a != c else ""))
    return out


def quad_forms() -> list[str]:
    es = ", ".join(f"e{i}" for i in range(N))
    out = ["@njit(error_model=\"numpy\", inline=\"always\")",
           f"def quad_forms(P, {es}):",
           '    """``(e^T P^-1 e, e_2^T P_2^-1 e_2)`` for SPD ``P`` (6, 6), by one Cholesky factorisation',
           '    (the factor of the leading 2 x 2 block is the leading block of the factor)."""']
    _load_upper(out)
    for j in range(N):
        d = p(j, j) + "".join(f" - l{j}{k} * l{j}{k}" for k in range(j))
        out.append(f"    l{j}{j} = math.sqrt({d})")
        for i in range(j + 1, N):
            s = p(i, j) + "".join(f" - l{i}{k} * l{j}{k}" for k in range(j))
            out.append(f"    l{i}{j} = ({s}) / l{j}{j}")
    for j in range(N):
        s = f"e{j}" + "".join(f" - l{j}{k} * w{k}" for k in range(j))
        out.append(f"    w{j} = ({s}) / l{j}{j}")
    acc = "0.0"
    for j in range(N):
        out.append(f"    full = {acc} + w{j} * w{j}")
        acc = "full"
        if j == 1:
            out.append("    part = full")
    out.append("    return full, part")
    return out


def source() -> str:
    head = ['"""The paper EKF\'s covariance arithmetic, unrolled.  GENERATED by scripts/gen_ekf_step.py: do',
            'not edit; edit the script and run it (tests/test_batch.py checks that this file is what it',
            'writes).  The loops these unroll, and what each computes, are in',
            ':mod:`shipekf.filters.batch_kernel`; the operations are in the loops\' order."""',
            "import math", "", "from shipekf.core.jit import njit", ""]
    body = []
    for part in (propagate(), update(2), update(3), quad_forms()):
        body += ["", *part, ""]
    return "\n".join(head + body).rstrip() + "\n"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = source()
    if argv == ["--check"]:
        ok = TARGET.is_file() and TARGET.read_text(encoding="utf-8") == text
        if not ok:
            print(f"{TARGET} is not what scripts/gen_ekf_step.py writes; run it", file=sys.stderr)
        return 0 if ok else 1
    if argv:
        print("usage: python scripts/gen_ekf_step.py [--check]", file=sys.stderr)
        return 2
    TARGET.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
