"""Numba kernels of the renderer: quad bounding boxes, ray casting, shading, visibility.

Every surface is a rectangle ("quad") ``o + s e1 + t e2`` with ``s, t`` in ``[0, 1]``
and ``e1`` perpendicular to ``e2``. For each quad the kernels visit only the pixels of
its projected bounding box (a z-buffer rasteriser whose per-pixel test is an exact
ray-plane intersection), so the cost is the projected area of the quads, not
``pixels x quads``. Rays are scaled so that their camera-frame ``z`` is 1, hence the
ray parameter of a hit is its depth. Kernels trust their inputs; validation is in
:mod:`workbench.scene.render`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["quad_bboxes", "raycast", "lightmaps", "shade", "visibility"]

# IEEE arithmetic (no fast-math): contraction to FMA or reassociation would make the
# bytes of an image depend on the CPU, and the same seed must give the same bytes;
# measured cost on the house benchmark: within noise
_FM = False


@njit(cache=True, fastmath=_FM)
def quad_bboxes(R, C, fx, fy, cx, cy, W, H, near, o, e1, e2, out):  # pragma: no cover - jit
    """Pixel bounding boxes ``(x0, y0, x1, y1)`` (x1, y1 exclusive) of the quads' images,
    after clipping each quad to the near plane ``z >= near``; empty boxes have x1 <= x0."""
    P = o.shape[0]
    pc = np.empty((4, 3))
    clip = np.empty((8, 3))
    for p in range(P):
        for k in range(4):
            a = 1.0 if (k == 1 or k == 2) else 0.0
            b = 1.0 if k >= 2 else 0.0
            for j in range(3):
                w = o[p, j] + a * e1[p, j] + b * e2[p, j] - C[j]
                pc[k, j] = w  # world offset, rotated below
        for k in range(4):
            x = R[0, 0] * pc[k, 0] + R[0, 1] * pc[k, 1] + R[0, 2] * pc[k, 2]
            y = R[1, 0] * pc[k, 0] + R[1, 1] * pc[k, 1] + R[1, 2] * pc[k, 2]
            z = R[2, 0] * pc[k, 0] + R[2, 1] * pc[k, 1] + R[2, 2] * pc[k, 2]
            pc[k, 0] = x
            pc[k, 1] = y
            pc[k, 2] = z
        n = 0
        for k in range(4):
            q = (k + 1) % 4
            zk, zq = pc[k, 2], pc[q, 2]
            if zk >= near:
                clip[n, 0], clip[n, 1], clip[n, 2] = pc[k, 0], pc[k, 1], zk
                n += 1
            if (zk >= near) != (zq >= near):
                f = (near - zk) / (zq - zk)
                clip[n, 0] = pc[k, 0] + f * (pc[q, 0] - pc[k, 0])
                clip[n, 1] = pc[k, 1] + f * (pc[q, 1] - pc[k, 1])
                clip[n, 2] = near
                n += 1
        if n == 0:
            out[p, 0], out[p, 1], out[p, 2], out[p, 3] = 0, 0, 0, 0
            continue
        umin, umax, vmin, vmax = 1e30, -1e30, 1e30, -1e30
        for k in range(n):
            u = fx * clip[k, 0] / clip[k, 2] + cx
            v = fy * clip[k, 1] / clip[k, 2] + cy
            umin, umax = min(umin, u), max(umax, u)
            vmin, vmax = min(vmin, v), max(vmax, v)
        out[p, 0] = max(0, min(W, int(math.floor(max(umin, -1.0)))))
        out[p, 1] = max(0, min(H, int(math.floor(max(vmin, -1.0)))))
        out[p, 2] = max(0, min(W, int(math.ceil(min(umax, W + 1.0))) + 1))
        out[p, 3] = max(0, min(H, int(math.ceil(min(vmax, H + 1.0))) + 1))


@njit(cache=True, fastmath=_FM, inline="always")
def _texel(off, tw, th, s, t, wrap):  # pragma: no cover - jit
    if wrap:
        s = s - math.floor(s)
        t = t - math.floor(t)
    col = int(s * tw)
    row = int((1.0 - t) * th)
    if col < 0:
        col = 0
    elif col >= tw:
        col = tw - 1
    if row < 0:
        row = 0
    elif row >= th:
        row = th - 1
    return off + row * tw + col


@njit(cache=True, fastmath=_FM)
def raycast(Rt, C, fx, fy, cx, cy, near, o, e1, e2, nrm, bbox, alpha, tex, rep, toff, wrap,
            tex_off, tex_w, tex_h, atlas, depth, prim, sbuf, tbuf):  # pragma: no cover - jit
    """Nearest hit per pixel: fills ``depth`` (inf where none), ``prim`` (-1 where none)
    and the quad coordinates ``sbuf``, ``tbuf``. Quads with ``alpha`` set are
    alpha-tested against their texture (``uint8`` RGBA atlas; texels with alpha < 128
    let the ray pass)."""
    P = o.shape[0]
    depth[:] = np.inf
    prim[:] = -1
    for p in range(P):
        x0, y0, x1, y1 = bbox[p, 0], bbox[p, 1], bbox[p, 2], bbox[p, 3]
        if x1 <= x0 or y1 <= y0:
            continue
        nx, ny, nz = nrm[p, 0], nrm[p, 1], nrm[p, 2]
        ox, oy, oz = o[p, 0] - C[0], o[p, 1] - C[1], o[p, 2] - C[2]
        num = nx * ox + ny * oy + nz * oz
        a1x, a1y, a1z = e1[p, 0], e1[p, 1], e1[p, 2]
        a2x, a2y, a2z = e2[p, 0], e2[p, 1], e2[p, 2]
        i11 = 1.0 / (a1x * a1x + a1y * a1y + a1z * a1z)
        i22 = 1.0 / (a2x * a2x + a2y * a2y + a2z * a2z)
        # d(u, v) = Rt @ (xc, yc, 1) = A * xc + B * yc + F
        for v in range(y0, y1):
            yc = (v + 0.5 - cy) / fy
            bx = Rt[0, 1] * yc + Rt[0, 2]
            by = Rt[1, 1] * yc + Rt[1, 2]
            bz = Rt[2, 1] * yc + Rt[2, 2]
            for u in range(x0, x1):
                xc = (u + 0.5 - cx) / fx
                dx = Rt[0, 0] * xc + bx
                dy = Rt[1, 0] * xc + by
                dz = Rt[2, 0] * xc + bz
                den = nx * dx + ny * dy + nz * dz
                if den == 0.0:
                    continue
                lam = num / den
                if lam < near or lam >= depth[v, u]:
                    continue
                px = lam * dx - ox
                py = lam * dy - oy
                pz = lam * dz - oz
                s = (px * a1x + py * a1y + pz * a1z) * i11
                if s < 0.0 or s > 1.0:
                    continue
                t = (px * a2x + py * a2y + pz * a2z) * i22
                if t < 0.0 or t > 1.0:
                    continue
                if alpha[p]:
                    k = tex[p]
                    idx = _texel(tex_off[k], tex_w[k], tex_h[k], s * rep[p, 0] + toff[p, 0],
                                 t * rep[p, 1] + toff[p, 1], wrap[p])
                    if atlas[idx, 3] < 128:
                        continue
                depth[v, u] = lam
                prim[v, u] = p
                sbuf[v, u] = s
                tbuf[v, u] = t


@njit(cache=True, fastmath=_FM)
def lightmaps(o, e1, e2, nrm, lm_off, lm_w, lm_h, lights, ambient, falloff_m,
              out):  # pragma: no cover - jit
    """Irradiance on a grid over each quad, for both sides (``out[:, 0]`` on the side of
    ``+nrm``): ambient + sum of point lights with Lambert's cosine, a soft inverse-square
    falloff ``1 / (1 + d^2 / falloff_m^2)`` and a downward-facing panel's cosine."""
    P = o.shape[0]
    L = lights.shape[0]
    inv_r2 = 1.0 / (falloff_m * falloff_m)
    for p in range(P):
        gw, gh, off = lm_w[p], lm_h[p], lm_off[p]
        for j in range(gh):
            t = j / (gh - 1) if gh > 1 else 0.5
            for i in range(gw):
                s = i / (gw - 1) if gw > 1 else 0.5
                hx = o[p, 0] + s * e1[p, 0] + t * e2[p, 0]
                hy = o[p, 1] + s * e1[p, 1] + t * e2[p, 1]
                hz = o[p, 2] + s * e1[p, 2] + t * e2[p, 2]
                for side in range(2):
                    sg = 1.0 if side == 0 else -1.0
                    nx, ny, nz = sg * nrm[p, 0], sg * nrm[p, 1], sg * nrm[p, 2]
                    light = ambient
                    for k in range(L):
                        lx, ly, lz = lights[k, 0] - hx, lights[k, 1] - hy, lights[k, 2] - hz
                        d2 = lx * lx + ly * ly + lz * lz + 1e-9
                        inv_d = 1.0 / math.sqrt(d2)
                        cos_s = (nx * lx + ny * ly + nz * lz) * inv_d
                        if cos_s <= 0.0:
                            continue
                        cos_l = 0.35 + 0.65 * max(0.0, lz * inv_d)
                        light += lights[k, 3] * cos_s * cos_l / (1.0 + d2 * inv_r2)
                    out[off + j * gw + i, side] = light


@njit(cache=True, fastmath=_FM)
def shade(Rt, fx, fy, cx, cy, prim, sbuf, tbuf, nrm, tex, rep, toff, wrap, tint, emissive,
          tex_off, tex_w, tex_h, tex_scale, atlas, lm_off, lm_w, lm_h, lmap, background, gain,
          out):  # pragma: no cover - jit
    """Colour per pixel = texel x ``tex_scale`` x tint x irradiance (bilinear in the quad's
    light map, on the side facing the camera; emissive quads: their own level) x ``gain``."""
    H, W = prim.shape
    for v in range(H):
        yc = (v + 0.5 - cy) / fy
        for u in range(W):
            p = prim[v, u]
            if p < 0:
                out[v, u, 0] = background[0]
                out[v, u, 1] = background[1]
                out[v, u, 2] = background[2]
                continue
            s = sbuf[v, u]
            t = tbuf[v, u]
            k = tex[p]
            idx = _texel(tex_off[k], tex_w[k], tex_h[k], s * rep[p, 0] + toff[p, 0],
                         t * rep[p, 1] + toff[p, 1], wrap[p])
            if emissive[p] > 0.0:
                light = emissive[p]
            else:
                xc = (u + 0.5 - cx) / fx
                dn = (nrm[p, 0] * (Rt[0, 0] * xc + Rt[0, 1] * yc + Rt[0, 2])
                      + nrm[p, 1] * (Rt[1, 0] * xc + Rt[1, 1] * yc + Rt[1, 2])
                      + nrm[p, 2] * (Rt[2, 0] * xc + Rt[2, 1] * yc + Rt[2, 2]))
                side = 1 if dn > 0.0 else 0
                gw, gh = lm_w[p], lm_h[p]
                fs = s * (gw - 1)
                ft = t * (gh - 1)
                i0 = min(int(fs), gw - 2)
                j0 = min(int(ft), gh - 2)
                a = fs - i0
                b = ft - j0
                base = lm_off[p] + j0 * gw + i0
                light = ((1.0 - a) * (1.0 - b) * lmap[base, side] + a * (1.0 - b)
                         * lmap[base + 1, side] + (1.0 - a) * b * lmap[base + gw, side]
                         + a * b * lmap[base + gw + 1, side])
            f = light * gain * tex_scale[k]
            out[v, u, 0] = min(atlas[idx, 0] * tint[p, 0] * f, 1.0)
            out[v, u, 1] = min(atlas[idx, 1] * tint[p, 1] * f, 1.0)
            out[v, u, 2] = min(atlas[idx, 2] * tint[p, 2] * f, 1.0)


@njit(cache=True, fastmath=_FM)
def visibility(Rt, C, fx, fy, cx, cy, near, o, e1, e2, nrm, bbox, code, depth, inst,
               eps, counts, vis_box):  # pragma: no cover - jit
    """For each item quad: ``counts[q] = (pixels whose ray meets the quad, of those the
    ones not occluded)`` and the bounding box of the visible pixels. A pixel is
    visible when the nearest hit is the item itself (``inst == code[q]``) or lies
    no nearer than the quad (seen through an open doorway)."""
    Q = o.shape[0]
    for q in range(Q):
        counts[q, 0] = 0
        counts[q, 1] = 0
        vis_box[q, 0], vis_box[q, 1], vis_box[q, 2], vis_box[q, 3] = 1 << 30, 1 << 30, -1, -1
        x0, y0, x1, y1 = bbox[q, 0], bbox[q, 1], bbox[q, 2], bbox[q, 3]
        if x1 <= x0 or y1 <= y0:
            continue
        nx, ny, nz = nrm[q, 0], nrm[q, 1], nrm[q, 2]
        ox, oy, oz = o[q, 0] - C[0], o[q, 1] - C[1], o[q, 2] - C[2]
        num = nx * ox + ny * oy + nz * oz
        i11 = 1.0 / (e1[q, 0] ** 2 + e1[q, 1] ** 2 + e1[q, 2] ** 2)
        i22 = 1.0 / (e2[q, 0] ** 2 + e2[q, 1] ** 2 + e2[q, 2] ** 2)
        for v in range(y0, y1):
            yc = (v + 0.5 - cy) / fy
            for u in range(x0, x1):
                xc = (u + 0.5 - cx) / fx
                dx = Rt[0, 0] * xc + Rt[0, 1] * yc + Rt[0, 2]
                dy = Rt[1, 0] * xc + Rt[1, 1] * yc + Rt[1, 2]
                dz = Rt[2, 0] * xc + Rt[2, 1] * yc + Rt[2, 2]
                den = nx * dx + ny * dy + nz * dz
                if den == 0.0:
                    continue
                lam = num / den
                if lam < near:
                    continue
                px, py, pz = lam * dx - ox, lam * dy - oy, lam * dz - oz
                s = (px * e1[q, 0] + py * e1[q, 1] + pz * e1[q, 2]) * i11
                t = (px * e2[q, 0] + py * e2[q, 1] + pz * e2[q, 2]) * i22
                if s < 0.0 or s > 1.0 or t < 0.0 or t > 1.0:
                    continue
                counts[q, 0] += 1
                if inst[v, u] == code[q] or depth[v, u] >= lam - eps:
                    counts[q, 1] += 1
                    vis_box[q, 0] = min(vis_box[q, 0], u)
                    vis_box[q, 1] = min(vis_box[q, 1], v)
                    vis_box[q, 2] = max(vis_box[q, 2], u + 1)
                    vis_box[q, 3] = max(vis_box[q, 3], v + 1)
