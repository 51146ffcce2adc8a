#!/usr/bin/env python3
"""COLMAP's pairwise matching as a reference for evortho's (issue 22).

Reads a COLMAP 3.8 database after feature_extractor + a matcher and writes,
per image pair (by image names, a < b), COLMAP's putative matches (`matches`
rows: after its ratio test and cross check), its verified inliers
(`two_view_geometries` rows) and the model (config). With --evortho CSV
(bench/matching_diagnostic's output) it also compares the two, once on all
pairs COLMAP verifies and once on evortho's candidate pairs.

  bench/colmap_pairs.py DB [--csv OUT] [--evortho matching_diagnostic.csv]

Standard library only (sqlite3).
"""
import argparse
import csv
import sqlite3
import statistics
import sys

PAIR_ID_FACTOR = 2147483647  # COLMAP: pair_id = id1 * 2147483647 + id2, id1 < id2
# TwoViewGeometry::ConfigurationType in COLMAP 3.8 (src/estimators/two_view_geometry.h).
CONFIGS = {0: "undefined", 1: "degenerate", 2: "calibrated", 3: "uncalibrated",
           4: "planar", 5: "panoramic", 6: "planar_or_panoramic", 7: "watermark",
           8: "multiple"}
MIN_VERIFIED_CONFIG = 2  # calibrated and above carry inliers


def read_colmap(db_path):
    """{(name_a, name_b): {"matches", "inliers", "config", "model"}}, name_a < name_b."""
    con = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    names = dict(con.execute("SELECT image_id, name FROM images"))
    keypoints = [r for (r,) in con.execute("SELECT rows FROM keypoints")]
    pairs = {}

    def key(pair_id):
        id2 = pair_id % PAIR_ID_FACTOR
        id1 = (pair_id - id2) // PAIR_ID_FACTOR
        a, b = names[id1], names[id2]
        return (a, b) if a < b else (b, a)

    for pair_id, rows in con.execute("SELECT pair_id, rows FROM matches"):
        pairs.setdefault(key(pair_id), {"matches": 0, "inliers": 0, "config": 0})["matches"] = rows
    for pair_id, rows, config in con.execute(
            "SELECT pair_id, rows, config FROM two_view_geometries"):
        p = pairs.setdefault(key(pair_id), {"matches": 0, "inliers": 0, "config": 0})
        p["config"] = config
        p["inliers"] = rows if config >= MIN_VERIFIED_CONFIG else 0
    for p in pairs.values():
        p["model"] = CONFIGS.get(p["config"], str(p["config"]))
    con.close()
    return names, keypoints, pairs


def read_evortho(csv_path):
    """{matcher: {(a, b): (inliers, verified, model, mutual, best model inliers)}} from
    matching_diagnostic's CSV."""
    out = {}
    with open(csv_path, newline="") as f:
        for r in csv.DictReader(f):
            a, b = r["image_a"], r["image_b"]
            k = (a, b) if a < b else (b, a)
            out.setdefault(r["matcher"], {})[k] = (
                int(r["inliers"]), r["verified"] == "1", r["model"], int(r["mutual"]),
                max(int(r["h_inliers"]), int(r["f_inliers"])))
    return out


def median(v):
    return statistics.median(v) if v else 0


def pct(a, b):
    return f"{100.0 * a / b:.1f} %" if b else "-"


def compare(title, keys, colmap, ev):
    """One block of the table on the pairs `keys`; ev = {(a, b): (inliers, verified, model)}."""
    cv = [k for k in keys if colmap.get(k, {}).get("inliers", 0) > 0]
    evv = [k for k in keys if k in ev and ev[k][1]]
    both = [k for k in cv if k in ev and ev[k][1]]
    c_inl = [colmap[k]["inliers"] for k in both]
    e_inl = [ev[k][0] for k in both]
    ratio = [e / c for e, c in zip(e_inl, c_inl)]
    print(f"  {title}: {len(keys)} pairs")
    print(f"    COLMAP verified {len(cv)}, evortho verified {len(evv)}, both {len(both)} "
          f"({pct(len(both), len(cv))} of COLMAP's; target >= 90 %), "
          f"evortho only {len(set(evv) - set(cv))}")
    print(f"    on the {len(both)} common pairs: median inliers COLMAP {median(c_inl):.0f}, "
          f"evortho {median(e_inl):.0f} ({pct(median(e_inl), median(c_inl))}; target >= 80 %); "
          f"total {sum(c_inl)} / {sum(e_inl)} ({pct(sum(e_inl), sum(c_inl))}); "
          f"median per-pair ratio {median(ratio):.3f}")
    print(f"    putatives on the common pairs: median COLMAP {median([colmap[k]['matches'] for k in both]):.0f} "
          f"(ratio test + cross check), evortho {median([ev[k][3] for k in both]):.0f} (ratio + mutual)")
    lost = [k for k in cv if not (k in ev and ev[k][1])]
    if lost:
        li = sorted(colmap[k]["inliers"] for k in lost)
        print(f"    COLMAP-verified pairs evortho does not verify: {len(lost)}, COLMAP inliers "
              f"median {median(li):.0f} (min {li[0]}, max {li[-1]}); "
              f"{sum(1 for k in lost if k not in ev)} not among evortho's candidates")
        tried = [k for k in lost if k in ev]
        if tried:
            print(f"    of those tried by evortho ({len(tried)}): median putatives "
                  f"{median([ev[k][3] for k in tried]):.0f}, median best-model inliers "
                  f"{median([ev[k][4] for k in tried]):.0f}; COLMAP putatives "
                  f"{median([colmap[k]['matches'] for k in tried]):.0f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("db")
    ap.add_argument("--csv", help="write the per-pair table here (default stdout)")
    ap.add_argument("--evortho", help="matching_diagnostic CSV to compare with")
    args = ap.parse_args()
    names, keypoints, colmap = read_colmap(args.db)

    out = open(args.csv, "w", newline="") if args.csv else sys.stdout
    w = csv.writer(out)
    w.writerow(["image_a", "image_b", "matches", "inliers", "config", "model"])
    for (a, b), p in sorted(colmap.items()):
        w.writerow([a, b, p["matches"], p["inliers"], p["config"], p["model"]])
    if args.csv:
        out.close()

    verified = {k: p for k, p in colmap.items() if p["inliers"] > 0}
    models = {}
    for p in verified.values():
        models[p["model"]] = models.get(p["model"], 0) + 1
    print(f"COLMAP: {len(names)} images, median {median(keypoints):.0f} keypoints, {len(colmap)} matched pairs, {len(verified)} verified "
          f"(config >= 2), median inliers {median([p['inliers'] for p in verified.values()]):.0f}; "
          f"models: " + ", ".join(f"{m} {n}" for m, n in sorted(models.items())))
    if not args.evortho:
        return
    ev = read_evortho(args.evortho)
    # Candidate pairs COLMAP matched (all of them after matches_importer on the
    # candidate list; a spatial matcher picks its own pairs).
    candidates = sorted(k for k in ev.get("flann", {}) if k in colmap)
    untried = [k for k in ev.get("flann", {}) if k not in colmap]
    print(f"evortho: {len(ev.get('flann', {}))} candidate pairs, {len(untried)} of them not matched "
          f"by COLMAP ({sum(1 for k in untried if ev['flann'][k][1])} of those verified by evortho's "
          f"FLANN); COLMAP-verified pairs that are not evortho candidates: "
          f"{sum(1 for k in verified if k not in ev.get('flann', {}))}")
    # What the pipeline keeps: FLANN, else the guided rematch of the pairs it lost (stage 3b).
    if "guided" in ev:
        ev["flann+guided"] = dict(ev["flann"])
        for k, g in ev["guided"].items():
            if g[1]:
                ev["flann+guided"][k] = g
    for matcher in ["flann", "flann+guided", "bf"]:
        if matcher not in ev:
            continue
        print(f"evortho {matcher}:")
        compare("all COLMAP-verified pairs", sorted(verified), colmap, ev[matcher])
        compare("evortho's candidate pairs that COLMAP matched", candidates, colmap, ev[matcher])


if __name__ == "__main__":
    main()
