"""The numba kernels of SIFT flow's dual-layer loopy belief propagation: data and range
terms, truncated-L1 messages, directional sweeps, dual-layer updates, decisions and the
exact energy of a labelling."""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

INF32 = np.float32(np.inf)  # float32 constants keep the kernels in single precision

# ----------------------------------------------------------------------------- BP kernels


@njit(cache=True, parallel=True)
def _data_term(
    s1: NDArray[np.uint8],
    s2: NDArray[np.uint8],
    off: NDArray[np.int32],
    win: int,
    trunc: float,
) -> NDArray[np.float32]:
    """D[y, x, iv, iu] = |s1(y, x) - s2(y + v, x + u)|_1 (quantised), -1 outside image 2."""
    h, w, c = s1.shape
    h2, w2, _ = s2.shape
    nl = 2 * win + 1
    dat = np.empty((h, w, nl, nl), dtype=np.float32)
    for y in prange(h):
        for x in range(w):
            ou = off[0, y, x] - win
            ov = off[1, y, x] - win
            for iv in range(nl):
                ty = y + ov + iv
                for iu in range(nl):
                    tx = x + ou + iu
                    if ty < 0 or ty >= h2 or tx < 0 or tx >= w2:
                        dat[y, x, iv, iu] = -1.0
                        continue
                    acc = np.int32(0)
                    for ch in range(c):
                        acc += abs(np.int32(s1[y, x, ch]) - np.int32(s2[ty, tx, ch]))
                    val = np.float32(acc)
                    if val > trunc:
                        val = np.float32(trunc)
                    dat[y, x, iv, iu] = val
    return dat


@njit(cache=True, parallel=True)
def _fill_outside(dat: NDArray[np.float32], value: float) -> None:
    h, w, nl, _ = dat.shape
    for y in prange(h):
        for x in range(w):
            for a in range(nl):
                for b in range(nl):
                    if dat[y, x, a, b] < 0:
                        dat[y, x, a, b] = value


@njit(cache=True)
def _send(
    hbuf: NDArray[np.float32],
    f: NDArray[np.float32],
    out: NDArray[np.float32],
    shift: int,
    s: np.float32,
    trunc: np.float32,
) -> None:
    """Truncated-L1 min-convolution: out[j] = min_i hbuf[i] + min(s |i - (j + shift)|, trunc),
    then normalised to min 0 (labels of the receiver, j, index flow ``o_dst + j - W``)."""
    nl = hbuf.shape[0]
    mn = hbuf[0]
    for i in range(nl):
        f[i] = hbuf[i]
        if hbuf[i] < mn:
            mn = hbuf[i]
    for i in range(1, nl):
        if f[i - 1] + s < f[i]:
            f[i] = f[i - 1] + s
    for i in range(nl - 2, -1, -1):
        if f[i + 1] + s < f[i]:
            f[i] = f[i + 1] + s
    cap = mn + trunc
    omin = INF32
    for j in range(nl):
        i = j + shift
        if i < 0:
            val = f[0] - s * np.float32(i)
        elif i >= nl:
            val = f[nl - 1] + s * np.float32(i - nl + 1)
        else:
            val = f[i]
        if val > cap:
            val = cap
        out[j] = val
        if val < omin:
            omin = val
    for j in range(nl):
        out[j] -= omin


@njit(cache=True, parallel=True)
def _hsweeps(
    msg: NDArray[np.float32],
    dual: NDArray[np.float32],
    rng: NDArray[np.float32],
    off: NDArray[np.int32],
    s: np.float32,
    trunc: np.float32,
) -> None:
    # msg[p, k, y, x, :]: into (y, x) of layer p from its neighbour k (0 left, 1 right,
    # 2 up, 3 down). Left-to-right then right-to-left, each row independently.
    _, _, h, w, nl = msg.shape
    for y in prange(h):
        hbuf = np.empty(nl, dtype=np.float32)
        f = np.empty(nl, dtype=np.float32)
        for p in range(2):
            for x in range(w - 1):
                for i in range(nl):
                    hbuf[i] = (
                        rng[p, y, x, i]
                        + dual[p, y, x, i]
                        + msg[p, 0, y, x, i]
                        + msg[p, 2, y, x, i]
                        + msg[p, 3, y, x, i]
                    )
                _send(hbuf, f, msg[p, 0, y, x + 1], off[p, y, x + 1] - off[p, y, x], s, trunc)
            for x in range(w - 1, 0, -1):
                for i in range(nl):
                    hbuf[i] = (
                        rng[p, y, x, i]
                        + dual[p, y, x, i]
                        + msg[p, 1, y, x, i]
                        + msg[p, 2, y, x, i]
                        + msg[p, 3, y, x, i]
                    )
                _send(hbuf, f, msg[p, 1, y, x - 1], off[p, y, x - 1] - off[p, y, x], s, trunc)


@njit(cache=True, parallel=True)
def _vsweeps(
    msg: NDArray[np.float32],
    dual: NDArray[np.float32],
    rng: NDArray[np.float32],
    off: NDArray[np.int32],
    s: np.float32,
    trunc: np.float32,
) -> None:
    _, _, h, w, nl = msg.shape
    for x in prange(w):
        hbuf = np.empty(nl, dtype=np.float32)
        f = np.empty(nl, dtype=np.float32)
        for p in range(2):
            for y in range(h - 1):
                for i in range(nl):
                    hbuf[i] = (
                        rng[p, y, x, i]
                        + dual[p, y, x, i]
                        + msg[p, 0, y, x, i]
                        + msg[p, 1, y, x, i]
                        + msg[p, 2, y, x, i]
                    )
                _send(hbuf, f, msg[p, 2, y + 1, x], off[p, y + 1, x] - off[p, y, x], s, trunc)
            for y in range(h - 1, 0, -1):
                for i in range(nl):
                    hbuf[i] = (
                        rng[p, y, x, i]
                        + dual[p, y, x, i]
                        + msg[p, 0, y, x, i]
                        + msg[p, 1, y, x, i]
                        + msg[p, 3, y, x, i]
                    )
                _send(hbuf, f, msg[p, 3, y - 1, x], off[p, y - 1, x] - off[p, y, x], s, trunc)


@njit(cache=True, parallel=True)
def _dual_update(
    msg: NDArray[np.float32],
    dual: NDArray[np.float32],
    rng: NDArray[np.float32],
    dat: NDArray[np.float32],
) -> None:
    _, _, h, w, nl = msg.shape
    for y in prange(h):
        hu = np.empty(nl, dtype=np.float32)
        hv = np.empty(nl, dtype=np.float32)
        for x in range(w):
            for i in range(nl):
                hu[i] = rng[0, y, x, i]
                hv[i] = rng[1, y, x, i]
                for k in range(4):
                    hu[i] += msg[0, k, y, x, i]
                    hv[i] += msg[1, k, y, x, i]
            # u -> v: m(v) = min_u D(v, u) + hu(u)
            mv = INF32
            for iv in range(nl):
                best = INF32
                for iu in range(nl):
                    val = dat[y, x, iv, iu] + hu[iu]
                    if val < best:
                        best = val
                dual[1, y, x, iv] = best
                if best < mv:
                    mv = best
            for iv in range(nl):
                dual[1, y, x, iv] -= mv
            mu = INF32
            for iu in range(nl):
                best = INF32
                for iv in range(nl):
                    val = dat[y, x, iv, iu] + hv[iv]
                    if val < best:
                        best = val
                dual[0, y, x, iu] = best
                if best < mu:
                    mu = best
            for iu in range(nl):
                dual[0, y, x, iu] -= mu


@njit(cache=True, parallel=True)
def _decide(
    msg: NDArray[np.float32],
    dual: NDArray[np.float32],
    rng: NDArray[np.float32],
    labels: NDArray[np.int32],
) -> None:
    _, _, h, w, nl = msg.shape
    for y in prange(h):
        for p in range(2):
            for x in range(w):
                best = INF32
                arg = 0
                for i in range(nl):
                    b = rng[p, y, x, i] + dual[p, y, x, i]
                    for k in range(4):
                        b += msg[p, k, y, x, i]
                    if b < best:
                        best = b
                        arg = i
                labels[p, y, x] = arg


@njit(cache=True, parallel=True)
def _labelling_energy(
    dat: NDArray[np.float32],
    rng: NDArray[np.float32],
    off: NDArray[np.int32],
    labels: NDArray[np.int32],
    s: float,
    trunc: float,
) -> tuple[float, float]:
    h, w, nl, _ = dat.shape
    rows = np.zeros(h)
    rows_data = np.zeros(h)
    for y in prange(h):
        acc = 0.0
        accd = 0.0
        for x in range(w):
            lu = labels[0, y, x]
            lv = labels[1, y, x]
            accd += dat[y, x, lv, lu]
            acc += rng[0, y, x, lu] + rng[1, y, x, lv]
            for p in range(2):
                fp = off[p, y, x] + labels[p, y, x]
                if x + 1 < w:
                    acc += min(s * abs(fp - off[p, y, x + 1] - labels[p, y, x + 1]), trunc)
                if y + 1 < h:
                    acc += min(s * abs(fp - off[p, y + 1, x] - labels[p, y + 1, x]), trunc)
        rows[y] = acc + accd
        rows_data[y] = accd
    return rows.sum(), rows_data.sum()


@njit(cache=True, parallel=True)
def _flow_data(
    s1: NDArray[np.uint8],
    s2: NDArray[np.uint8],
    u: NDArray[np.int64],
    v: NDArray[np.int64],
    trunc: float,
) -> NDArray[np.float64]:
    h, w, c = s1.shape
    h2, w2, _ = s2.shape
    out = np.empty((h, w))
    for y in prange(h):
        for x in range(w):
            ty = y + v[y, x]
            tx = x + u[y, x]
            if ty < 0 or ty >= h2 or tx < 0 or tx >= w2:
                out[y, x] = -1.0
                continue
            acc = np.int32(0)
            for ch in range(c):
                acc += abs(np.int32(s1[y, x, ch]) - np.int32(s2[ty, tx, ch]))
            out[y, x] = min(float(acc), trunc)
    return out
