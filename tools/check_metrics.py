#!/usr/bin/env python3
"""An independent implementation of every metric of docs/metrics.md, from the arrays that
`hoipage eval --inputs DIR` writes, checked against `hoipage eval --json`.

Written from docs/metrics.md with numpy only: closest points on triangles by brute force (every
query against every triangle, Ericson's region test, vectorised), inside/outside by generalised
winding numbers, nearest points by brute force. No code is shared with hoipage.

Usage: python3 tools/check_metrics.py INPUTS_DIR METRICS.json [--rtol 1e-6]
Exits 1 and lists every number that differs by more than rtol (relative)."""

import argparse
import json
import math
import os
import sys

import numpy as np

CHUNK = 1 << 21  # query × triangle pairs per batch


def closest_on_triangles(p, tri):
    """Distances (n, m) from points p (n, 3) to triangles tri (m, 3, 3)."""
    a, b, c = tri[None, :, 0], tri[None, :, 1], tri[None, :, 2]
    p = p[:, None, :]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        face = a + ab * (vb / denom)[..., None] + ac * (vc / denom)[..., None]
        e0 = a + ab * (d1 / (d1 - d3))[..., None]
        e2 = a + ac * (d2 / (d2 - d6))[..., None]
        e1 = b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[..., None]
    q = face
    conds = [
        (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0) & ((d4 - d3) + (d5 - d6) > 0), e1,
        (vb <= 0) & (d2 >= 0) & (d6 <= 0) & (d2 - d6 > 0), e2,
        (d6 >= 0) & (d5 <= d6), np.broadcast_to(c, face.shape),
        (vc <= 0) & (d1 >= 0) & (d3 <= 0) & (d1 - d3 > 0), e0,
        (d3 >= 0) & (d4 <= d3), np.broadcast_to(b, face.shape),
        (d1 <= 0) & (d2 <= 0), np.broadcast_to(a, face.shape),
    ]
    # Later tests in Ericson's order take precedence: apply them in reverse.
    for k in range(0, len(conds), 2):
        q = np.where(conds[k][..., None], conds[k + 1], q)
    return np.linalg.norm(q - p, axis=-1)


def distance_to(points, tri):
    out = np.empty(len(points))
    step = max(1, CHUNK // max(1, len(tri)))
    for i in range(0, len(points), step):
        out[i:i + step] = closest_on_triangles(points[i:i + step], tri).min(axis=1)
    return out


def winding(points, tri):
    out = np.empty(len(points))
    step = max(1, CHUNK // max(1, len(tri)))
    for i in range(0, len(points), step):
        p = points[i:i + step, None, :]
        a, b, c = tri[None, :, 0] - p, tri[None, :, 1] - p, tri[None, :, 2] - p
        la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
        det = (a * np.cross(b, c)).sum(-1)
        den = la * lb * lc + (a * b).sum(-1) * lc + (b * c).sum(-1) * la + (c * a).sum(-1) * lb
        out[i:i + step] = (2 * np.arctan2(det, den)).sum(axis=1) / (4 * math.pi)
    return out


def signed(points, tri):
    d = distance_to(points, tri)
    return np.where(np.abs(winding(points, tri)) >= 0.5, -d, d)


def nearest(points, cloud):
    out = np.empty(len(points))
    for i in range(0, len(points), 256):
        out[i:i + 256] = np.sqrt(((points[i:i + 256, None] - cloud[None]) ** 2).sum(-1).min(1))
    return out


def thin(v, n):
    return v if len(v) <= n else v[[i * len(v) // n for i in range(n)]]


def median(v):
    v = np.asarray([x for x in v if not math.isnan(x)])
    return float("nan") if len(v) == 0 else float(np.median(v))


def nanmax(v):
    v = [x for x in v if not math.isnan(x)]
    return max(v) if v else float("nan")


def angle_deg(a, b):
    return math.degrees(math.acos(min(1.0, max(-1.0, (np.trace(a.T @ b) - 1) / 2))))


def smooth(series, fps):
    s = np.asarray(series)  # (T, K, 3)
    if len(s) < 3:
        return 0.0, 0.0, 0.0, 0, 0
    second = np.linalg.norm(s[:-2] - 2 * s[1:-1] + s[2:], axis=-1)
    mid = np.linalg.norm(s[1:-1] - 0.5 * (s[:-2] + s[2:]), axis=-1)
    third = np.linalg.norm(s[3:] - 3 * s[2:-1] + 3 * s[1:-2] - s[:-3], axis=-1) if len(s) >= 4 else np.zeros(0)
    return mid.sum(), second.sum(), third.sum(), second.size, third.size


def metrics(d):
    inp = json.load(open(os.path.join(d, "inputs.json")))
    load = lambda name: np.load(os.path.join(d, name))
    st = inp["settings"]
    fps, T = inp["fps"], inp["frame_count"]
    poses = load("poses.npy")
    truth = load("truth.npy") if os.path.exists(os.path.join(d, "truth.npy")) else None
    cams = load("cameras.npy")
    objs = []
    for k, o in enumerate(inp["objects"]):
        pos, tris = load(f"object_{k}_positions.npy"), load(f"object_{k}_triangles.npy")
        fp = load(f"object_{k}_face_part.npy") if o["face_part"] else None
        objs.append(dict(o, tri=pos[tris], lo=pos.min(0), hi=pos.max(0), face_part=fp, points=load(f"object_{k}_points.npy"),
                         point_part=load(f"object_{k}_point_part.npy"), sym=load(f"object_{k}_symmetry.npy")))
    people = [dict(v=load(f"person_{k}_vertices.npy"), parts=load(f"person_{k}_parts.npy")) for k in range(len(inp["people"]))]
    m = {}
    # smoothness
    for key, sets in (("human", [p["v"] for p in people]),
                      ("object", [[(P[:3, :3] @ corners(o["points"]).T).T + P[:3, 3] for P in poses[k]] for k, o in enumerate(objs)])):
        tot = [0.0, 0.0, 0.0, 0, 0]
        for s in sets:
            tot = [a + b for a, b in zip(tot, smooth(s, fps))]
        n2, n3 = max(tot[3], 1), max(tot[4], 1)
        m[f"{key}_smoothness"] = tot[0] / n2
        m[f"{key}_acceleration"] = tot[1] / n2 * fps * fps
        m[f"{key}_jerk"] = tot[2] / n3 * fps ** 3
    # collision, penetration, contact
    margin = st["contact_distance_m"]
    fractions, closest, maxd, meand, meanp = [], [], [], [], []
    tally = {}
    for t in range(T):
        fr, close, dmax, dsum, count, npen = [], math.inf, 0.0, 0.0, 0, 0
        for p in people:
            v = p["v"][t]
            depth = np.zeros(len(v))
            for k, o in enumerate(objs):
                P = poses[k][t]
                x = (v - P[:3, 3]) @ P[:3, :3]
                inbox = ~((x < o["lo"] - margin).any(1) | (x > o["hi"] + margin).any(1))
                if inbox.any():
                    s = signed(x[inbox], o["tri"])
                    close = min(close, s.min())
                    depth[inbox] = np.maximum(depth[inbox], -s)
            inside = depth > 0
            fr.append(float((~inside).sum()) / len(v))
            if inside.any():
                dmax = max(dmax, depth[inside].max())
            dsum += depth[inside].sum()
            npen += int(inside.sum())
            count += len(v)
            for code in np.unique(p["parts"]):
                sel = p["parts"] == code
                e = tally.setdefault(int(code), [0, 0, 0.0, 0.0])
                dd = depth[sel]
                e[0] += int(sel.sum())
                e[1] += int((dd > 0).sum())
                e[2] += float(dd[dd > 0].sum())
                e[3] = max(e[3], float(dd.max()) if len(dd) else 0.0)
        fractions.append(fr)
        closest.append(close)
        maxd.append(dmax)
        meand.append(dsum / max(count, 1))
        meanp.append(dsum / npen if npen else 0.0)
    flat = [x for f in fractions for x in f]
    m["non_collision"] = sum(flat) / max(len(flat), 1)
    m["non_collision_per_frame"] = [sum(f) / max(len(f), 1) for f in fractions]
    m["contact"] = sum(c < margin for c in closest) / max(T, 1)
    m["contact_colliding"] = sum(c < 0 for c in closest) / max(T, 1)
    n = sum(e[0] for e in tally.values())
    k_ = sum(e[1] for e in tally.values())
    s_ = sum(e[2] for e in tally.values())
    m["penetration.max_depth_cm"] = 100 * max([e[3] for e in tally.values()] + [0.0])
    m["penetration.mean_depth_cm"] = 0.0 if k_ == 0 else 100 * s_ / k_
    m["penetration.vertex_fraction"] = k_ / max(n, 1)
    m["penetration.mean_depth_all_vertices_cm"] = 100 * sum(meand) / max(T, 1)
    m["penetration.per_frame_max_depth_cm"] = [100 * x for x in maxd]
    m["penetration.per_frame_mean_depth_cm"] = [100 * x for x in meanp]
    for code, e in sorted(tally.items()):
        m[f"penetration.body_parts[{code}].max_depth_cm"] = 100 * e[3]
        m[f"penetration.body_parts[{code}].mean_depth_cm"] = 0.0 if e[1] == 0 else 100 * e[2] / e[1]
        m[f"penetration.body_parts[{code}].vertex_fraction"] = e[1] / max(e[0], 1)
    # part-level contact
    tol = st["inside_tolerance_m"]
    samples = []
    for i, e in enumerate(inp["edges"]):
        o = objs[e["object"]]
        if o["face_part"] is not None and (o["face_part"] == e["part"]).any():
            part = o["tri"][o["face_part"] == e["part"]]
            dist = lambda x: distance_to(x, part)
        else:
            cloud = o["points"][o["point_part"] == e["part"]]
            dist = lambda x: nearest(x, cloud)
        per, sig = [], []
        for t in range(T):
            if e["other"]["kind"] == "body":
                p = people[e["other"]["person"]]
                y = p["v"][t][p["parts"] == e["other"]["body_part_code"]]
            else:
                q = objs[e["other"]["object"]]
                Q = poses[e["other"]["object"]][t]
                y = q["points"][q["point_part"] == e["other"]["part"]] @ Q[:3, :3].T + Q[:3, 3]
            P = poses[e["object"]][t]
            x = (y - P[:3, 3]) @ P[:3, :3]
            d = dist(x)
            s = signed(x, o["tri"])
            deepest = max(0.0, float((-s).max()))
            per.append(max(float(d.min()), deepest - tol))
            sig.append(float(np.where(s < 0, -d, d).min()))
        m[f"edges[{i}].per_frame"] = per
        m[f"edges[{i}].per_frame_signed"] = sig
        own = per if e["continuous"] else [min(per)]
        m[f"edges[{i}].accuracy"] = [sum(x < tau for x in own) / len(own) for tau in st["part_contact_thresholds_m"]]
        samples += own
    ns = max(len(samples), 1)
    m["part_contact_accuracy"] = [sum(s < tau for s in samples) / ns for tau in st["part_contact_thresholds_m"]]
    m["part_contact_distance"] = sum(samples) / ns
    # pose errors
    if truth is not None:
        for k, o in enumerate(objs):
            pts, up, S = o["points"], np.asarray(o["up"]), o["sym"]
            sample = thin(pts, st["pose_error_points"])
            centre = pts.mean(0)
            diam = 0.0
            dsample = thin(pts, st["diameter_points"])
            for i in range(0, len(dsample), 512):
                diam = max(diam, float(np.sqrt(((dsample[i:i + 512, None] - dsample[None]) ** 2).sum(-1).max())))
            r = {key: [] for key in ("rotation_deg", "tilt_deg", "translation_cm", "centre_cm", "rotation_sym_deg",
                                     "add_cm", "add_s_cm", "mssd_cm", "mspd_px")}
            for t in range(T):
                G, E = truth[k][t], poses[k][t]
                Rg, tg, Re, te = G[:3, :3], G[:3, 3], E[:3, :3], E[:3, 3]
                r["rotation_deg"].append(angle_deg(Rg, Re))
                r["tilt_deg"].append(math.degrees(math.acos(min(1, max(-1, float((Rg @ up) @ (Re @ up)))))))
                r["translation_cm"].append(100 * float(np.linalg.norm(tg - te)))
                r["centre_cm"].append(100 * float(np.linalg.norm((Rg @ centre + tg) - (Re @ centre + te))))
                r["rotation_sym_deg"].append(min(angle_deg(Rg @ s, Re) for s in S))
                est = sample @ Re.T + te
                r["add_cm"].append(100 * float(np.linalg.norm(est - (sample @ Rg.T + tg), axis=1).mean()))
                r["add_s_cm"].append(100 * float(nearest((est - tg) @ Rg, pts).mean()))
                r["mssd_cm"].append(100 * min(float(np.linalg.norm(est - (sample @ (Rg @ s).T + tg), axis=1).max()) for s in S))
                fx, fy, cx, cy = cams[t]
                def proj(x):
                    with np.errstate(divide="ignore", invalid="ignore"):
                        ok = x[:, 2] > 0
                        return np.stack([fx * x[:, 0] / x[:, 2] + cx, fy * x[:, 1] / x[:, 2] + cy], 1), ok
                pe, oke = proj(est)
                best = float("nan")
                for s in S:
                    pt, okt = proj(sample @ (Rg @ s).T + tg)
                    ok = oke & okt
                    if ok.any():
                        w = float(np.linalg.norm(pe[ok] - pt[ok], axis=1).max())
                        best = w if math.isnan(best) else min(best, w)
                r["mspd_px"].append(best)
            pre = f"pose_errors[{k}]."
            for key, v in r.items():
                m[pre + key] = v
            m[pre + "rotation_median_deg"] = median(r["rotation_deg"])
            m[pre + "rotation_max_deg"] = nanmax(r["rotation_deg"])
            m[pre + "tilt_median_deg"] = median(r["tilt_deg"])
            m[pre + "translation_median_cm"] = median(r["translation_cm"])
            m[pre + "translation_max_cm"] = nanmax(r["translation_cm"])
            m[pre + "centre_median_cm"] = median(r["centre_cm"])
            m[pre + "rotation_sym_median_deg"] = median(r["rotation_sym_deg"])
            m[pre + "rotation_sym_max_deg"] = nanmax(r["rotation_sym_deg"])
            m[pre + "diameter_m"] = diam
            m[pre + "add_median_cm"] = median(r["add_cm"])
            m[pre + "add_s_median_cm"] = median(r["add_s_cm"])
            m[pre + "add_median_diameters"] = median(r["add_cm"]) / (100 * diam)
            m[pre + "add_s_median_diameters"] = median(r["add_s_cm"]) / (100 * diam)
            m[pre + "add_01d"] = sum(x < 10 * diam for x in r["add_cm"]) / max(T, 1)
            m[pre + "add_s_01d"] = sum(x < 10 * diam for x in r["add_s_cm"]) / max(T, 1)
            m[pre + "mssd_median_cm"] = median(r["mssd_cm"])
            m[pre + "mssd_max_cm"] = nanmax(r["mssd_cm"])
            m[pre + "mspd_median_px"] = median(r["mspd_px"])
            m[pre + "pass_rates"] = [sum(1 for t in range(T) if r["rotation_sym_deg"][t] <= a and r["translation_cm"][t] <= b) / max(T, 1)
                                     for a, b in st["pass_thresholds"]]
    return m


def corners(points):
    lo, hi = points.min(0), points.max(0)
    return np.array([[hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]] for i in range(8)])


def lookup(h, key):
    """The value of a flattened key ("edges[0].per_frame", "penetration.body_parts[1].max_depth_cm")
    in hoipage's metrics; body parts are indexed by their label code."""
    cur = h
    for part in key.replace("]", "").split("."):
        name, _, idx = part.partition("[")
        cur = cur[name]
        if idx:
            if name == "body_parts":
                cur = next(b for b in cur if b["code"] == int(idx))
            else:
                cur = cur[int(idx)]
    if key.endswith("pass_rates"):
        cur = [r["fraction"] for r in cur]
    return cur


def compare(mine, theirs, rtol):
    bad = []
    for key, v in mine.items():
        w = lookup(theirs, key)
        a, b = np.atleast_1d(np.asarray(v, float)), np.atleast_1d(np.asarray(w if w is not None else math.nan, float))
        if a.shape != b.shape:
            bad.append(f"{key}: shape {a.shape} vs {b.shape}")
            continue
        both_nan = np.isnan(a) & np.isnan(b)
        ok = both_nan | (np.abs(a - b) <= rtol * np.maximum(np.abs(a), np.abs(b)) + 1e-12)
        if not ok.all():
            i = int(np.argmin(ok))
            bad.append(f"{key}[{i}]: {a[i]!r} here, {b[i]!r} in hoipage")
    return bad


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("inputs")
    ap.add_argument("metrics", help="hoipage eval --json output")
    ap.add_argument("--rtol", type=float, default=1e-6)
    a = ap.parse_args()
    theirs = json.load(open(a.metrics))["results"][0]["metrics"]
    mine = metrics(a.inputs)
    bad = compare(mine, theirs, a.rtol)
    print(f"{len(mine)} metrics compared, {len(bad)} differ by more than {a.rtol} (relative)")
    for line in bad:
        print("  " + line)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
